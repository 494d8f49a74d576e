"""`gi-bake web`: the page in a real browser (headless Chromium, WebGL 2 in SwiftShader) against
gi-view's own screenshot of the same bake, camera and mode, and the probes' interpolation in
JavaScript against gi's."""

import json

import numpy as np
import pytest
from scipy.ndimage import maximum_filter, minimum_filter

from gi.output.folder import BakeFolder

from browser import browser, frame, open_page, served
from gi_cli import run_gi, run_gi_all, run_view

pytestmark = pytest.mark.xdist_group("web")  # one worker: the bakes of `sites` are made once
SIZE = (320, 240)
SCENES = {"cornell": ["--resolution", "128", "--directions", "32", "--bounces", "2"],
          "room": ["--resolution", "128", "--directions", "16", "--bounces", "1"]}


@pytest.fixture(scope="module")
def sites(tmp_path_factory):
    """builtin:cornell (the demo's scene) and builtin:room (a dynamic vase, probes): baked
    small, each with its site."""
    root = tmp_path_factory.mktemp("web")
    runs = run_gi_all([["bake", f"builtin:{name}", "-o", root / name, *flags]
                       for name, flags in SCENES.items()], timeout=600)
    for r in runs:
        assert r.returncode == 0, r.stderr
    runs = run_gi_all([["web", root / name, "-o", root / f"{name}-web"] for name in SCENES])
    for r in runs:
        assert r.returncode == 0, r.stderr
    return root


def view(bake, mode: str, tmp_path) -> np.ndarray:
    from PIL import Image

    shot = tmp_path / f"view-{bake.name}-{mode}.png"
    r = run_view(bake, "--screenshot", shot, "--size", f"{SIZE[0]},{SIZE[1]}", "--mode", mode,
                 timeout=120)
    assert r.returncode == 0, r.stderr
    return np.asarray(Image.open(shot).convert("RGB"))


def agree(web: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """(fraction of pixels within 2 levels, fraction within 2 + the 3x3 range of gi-view's).

    2 levels: the lightmap's 8-bit RGBM (a relative error <= 0.5/255 in E) and each renderer's
    own rounding to 8 bits. Where geometry or a shadow has an edge, another rasteriser
    (SwiftShader, not llvmpipe) may give a pixel to the neighbouring triangle, and that pixel
    can take any value of its 3x3 neighbourhood: the local range."""
    d = np.abs(web.astype(int) - ref.astype(int))
    local = maximum_filter(ref, size=(3, 3, 1)).astype(int) - minimum_filter(ref, size=(3, 3, 1))
    return float((d <= 2).all(axis=2).mean()), float((d <= 2 + local).all(axis=2).mean())


@pytest.mark.parametrize("name", list(SCENES))
def test_page_draws_what_gi_view_draws(sites, name, tmp_path):
    bake, site = sites / name, sites / f"{name}-web"
    modes = ["full", "direct", "lightmap"] + (["sh"] if BakeFolder(bake).has_probes() else [])
    with served(site) as url, browser() as b:
        page, log = open_page(b, url, SIZE)
        frames = {mode: frame(page, mode) for mode in modes}
        assert page.evaluate("() => window.gi.three") == "187"
    assert log["errors"] == [], log["errors"]
    assert log["foreign"] == [], log["foreign"]  # nothing from outside the site: no CDN
    for mode in modes:
        web, ref = frames[mode], view(bake, mode, tmp_path)
        assert web.shape == ref.shape and ref.mean() > 5, mode
        # edges (triangles, shadows) are at most a few per cent of the pixels; the rest agree
        # within the quantisation, and everywhere within it plus the local range but for a
        # handful of pixels where sub-pixel triangles (the table's legs) are covered apart
        within, near = agree(web, ref)
        assert within >= 0.98 and near >= 0.999, (mode, within, near)


def test_dynamic_mesh_is_lit_by_its_own_probes(sites):
    bake, site = sites / "room", sites / "room-web"
    probes = BakeFolder(bake).probes()
    rng = np.random.default_rng(7)
    lo, hi = probes.positions.min(axis=0), probes.positions.max(axis=0)
    points = [*(lo + (hi - lo) * rng.uniform(-0.1, 1.1, (6, 3))), probes.positions[0]]
    with served(site) as url, browser() as b:
        page, log = open_page(b, url, SIZE)
        meshes = page.evaluate("() => window.gi.meshes")
        js = [page.evaluate(f"() => window.gi.probeSH({json.dumps(p.tolist())})")
              for p in points]
        full = frame(page, "full")
        page.evaluate("() => window.gi.setVisible('vase', false)")
        without = frame(page, "full")
    assert log["errors"] == []
    # the JavaScript interpolation is gi's: trilinear over the valid corners, per object
    for p, c in zip(points, js):
        np.testing.assert_allclose(np.asarray(c), probes.irradiance_coeffs_at(p)[:9],
                                   rtol=1e-9, atol=1e-12)
    vase = [m for m in meshes if m["dynamic"]]
    assert [m["name"] for m in vase] == ["vase"]
    np.testing.assert_allclose(vase[0]["sh"], probes.irradiance_coeffs_at(vase[0]["centre"])[:9],
                               rtol=1e-9, atol=1e-12)
    # on screen: lit, neither black nor blown out (the sum of all 91 probes would be)
    shown = np.abs(full.astype(int) - without.astype(int)).max(axis=2) > 0
    assert shown.sum() > 100
    level = full[shown].mean()
    assert 30 < level < 240, level


def test_probe_interpolation_in_javascript_is_gis(sites):
    """A grid with probes inside geometry (left out; all 8 corners inside: the nearest valid
    probe) and requested probes beyond the grid, in probes.json's form, through the page's
    function and through gi.probes.grid."""
    from gi.probes.grid import ProbeGrid, ProbeSet, probes_from_json, probes_to_json

    rng = np.random.default_rng(3)
    grid = ProbeGrid(np.array([-1.0, 0.2, -0.5]), np.array([0.5, 0.4, 0.7]), (4, 3, 3))
    n = 36 + 3
    inside = rng.uniform(size=n) < 0.3
    inside[[0, 1, 4, 5, 12, 13, 16, 17]] = True  # one whole cell
    probes = ProbeSet(np.concatenate([grid.positions(), rng.uniform(-1, 1, (3, 3))]),
                      rng.normal(size=(n, 9, 3)), inside, [str(i) for i in range(n)], 2, grid)
    doc = probes_to_json(probes)
    probes = probes_from_json(json.loads(json.dumps(doc)))
    points = [*rng.uniform(-2, 2.5, (40, 3)), grid.origin + 0.25 * grid.step]
    with served(sites / "room-web") as url, browser() as b:
        page, log = open_page(b, url, SIZE)
        js = page.evaluate("([doc, points]) => points.map((p) => window.gi.probeSHOf(doc, p))",
                           [doc, [p.tolist() for p in points]])
    assert log["errors"] == []
    for p, c in zip(points, js):
        np.testing.assert_allclose(np.asarray(c), probes.irradiance_coeffs_at(p), rtol=1e-9,
                                   atol=1e-12)


def test_serve_prints_its_url_and_serves_the_site(sites, tmp_path):
    import re
    import signal
    import subprocess
    import sys
    import urllib.request

    site = tmp_path / "site"
    p = subprocess.Popen([sys.executable, "-m", "gi", "web", sites / "room", "-o", site,
                          "--serve", "--port", "0"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline()
        url = re.search(r"at (http://127\.0\.0\.1:\d+/)", line).group(1)
        page = urllib.request.urlopen(url, timeout=10).read().decode()
        glb = urllib.request.urlopen(url + "baked.glb", timeout=10).read()
    finally:
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=20)
    assert '<script type="module" src="./gi-web.js">' in page
    assert glb == (site / "baked.glb").read_bytes() == (sites / "room" / "baked.glb").read_bytes()
    assert p.returncode == 143  # SIGTERM, as every gi-bake command


def test_web_refuses_what_is_not_a_bake(tmp_path):
    (tmp_path / "empty").mkdir()
    for folder in (tmp_path / "missing", tmp_path / "empty"):
        r = run_gi("web", folder, "-o", tmp_path / "site")
        assert r.returncode == 1 and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "not a gi-bake output" in r.stderr
    assert not (tmp_path / "site").exists()


def normal_mapped_plane(path) -> tuple[np.ndarray, float]:
    """A 2 m grey plane whose normal map tilts every normal 30 degrees toward +x (tangent-space
    (sin 30, 0, cos 30) in an 8-bit PNG), under a sun at 45 degrees elevation toward +x; as a
    .glb. Returns (the map's tangent-space normal as decoded, the albedo)."""
    import io

    from PIL import Image
    from scipy.spatial.transform import Rotation

    from gltf_builder import GltfBuilder, quad

    texel = np.round(255 * (0.5 + 0.5 * np.array([0.5, 0.0, np.sqrt(3) / 2]))).astype(np.uint8)
    png = io.BytesIO()
    Image.fromarray(np.tile(texel, (4, 4, 1))).save(png, format="PNG")
    g = GltfBuilder()
    offset = len(g.blob)
    g.blob += png.getvalue()
    g.blob += b"\0" * (-len(g.blob) % 4)
    g.tree["bufferViews"].append({"buffer": 0, "byteOffset": offset,
                                  "byteLength": len(png.getvalue())})
    g.tree["images"] = [{"bufferView": len(g.tree["bufferViews"]) - 1, "mimeType": "image/png"}]
    g.tree["textures"] = [{"source": 0}]
    albedo = 0.6
    mat = g.material(pbrMetallicRoughness={"baseColorFactor": [albedo] * 3 + [1]},
                     normalTexture={"index": 0})
    pos, faces, normals, uv = quad(2.0)
    g.node(mesh=g.mesh([g.primitive(pos, faces, normals, uv0=uv, material=mat)]), name="floor")
    travel = -np.array([np.cos(np.radians(45)), np.sin(np.radians(45)), 0.0])
    q = Rotation.align_vectors([travel], [[0, 0, -1.0]])[0].as_quat()  # the node's -Z
    g.tree["extensionsUsed"] = ["KHR_lights_punctual"]
    g.tree["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "directional", "intensity": 2.0, "color": [1, 1, 1]}]}}
    g.node(rotation=q.tolist(), extensions={"KHR_lights_punctual": {"light": 0}})
    path.write_bytes(g.glb())
    n = texel / 255 * 2 - 1
    return n / np.linalg.norm(n), albedo


def test_a_directional_bake_lights_the_normal_map_and_flat_does_not(tmp_path):
    """In the page and in gi-view (from baked.glb): every pixel of the plane has the same
    normal-mapped normal n (world: T n_x + N n_z, T = +x where u grows, as MikkTSpace makes
    it), so both must show albedo E(n) / pi with E(n) from eq. 8 on lightmap_sh.exr's
    coefficients (gi.sh.lightmap.irradiance), and in the flat mode albedo E / pi from
    lightmap.exr; each through exposure, Reinhard and sRGB. Tolerance: the signed-RGBM
    coefficients each within range/255 (a <= 1), the lightmap's RGBM within 0.5/255 of E, then
    one 8-bit level for the renderer's own rounding."""
    from gi.envmap.preview import tonemap
    from gi.sh.lightmap import irradiance

    n_t, albedo = normal_mapped_plane(tmp_path / "plane.glb")
    bake, site = tmp_path / "bake", tmp_path / "site"
    r = run_gi("bake", tmp_path / "plane.glb", "-o", bake, "--resolution", 32, "--directions",
               16, "--directional", "sh", "--quiet")
    assert r.returncode == 0, r.stderr
    assert run_gi("web", bake, "-o", site).returncode == 0
    folder = BakeFolder(bake)
    _, _, exposure = folder.camera()
    sh, _ = folder.sh()
    m = folder.image("chart") >= 0
    coeffs = sh[m].astype(float).mean(axis=0)  # the plane is lit alike everywhere
    n = np.array([n_t[0], n_t[2], 0.0])  # T = +x, N = +y; the map has no B part
    e_dir = irradiance(coeffs, n)
    e_flat = folder.image("lightmap")[m].astype(float).mean(axis=0)
    r = np.abs(sh[m]).max(axis=(0, 2))  # each texture's range: L00, L1m1 (y), L10 (z), L11 (x)
    # and the EXR's half floats, from which the coefficients here are read (2^-11 of each)
    d_dir = (0.886227 * r[0] + 1.023327 * (abs(n[1]) * r[1] + abs(n[2]) * r[2] +
                                           abs(n[0]) * r[3])) * (1 / 255 + 2.0 ** -11)
    with served(site) as url, browser() as b:
        page, log = open_page(b, url, SIZE)
        assert page.evaluate("() => window.gi.directional") is True
        shots = {mode: frame(page, mode) for mode in ("full", "flat")}
    assert log["errors"] == [], log["errors"]
    for mode, e, d in (("full", e_dir, d_dir), ("flat", e_flat, 0.5 / 255 * e_flat.max())):
        lo, hi = (tonemap(albedo * (e + s * d)[None, None] / np.pi, exposure)[0, 0].astype(int)
                  for s in (-1, 1))
        for who, shot in (("web", shots[mode]), ("gi-view", view(bake / "baked.glb", mode,
                                                                   tmp_path))):
            plane = shot[shot.sum(axis=2) > 30]  # the black background left out
            got = np.median(plane, axis=0)
            assert np.all(got >= lo - 1) and np.all(got <= hi + 1), (who, mode, got, lo, hi)
    assert e_dir[0] > 1.1 * e_flat[0]  # tilted toward the sun: brighter than flat (1.18x)
