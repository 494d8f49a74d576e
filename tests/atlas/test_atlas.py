"""The atlas: lightmap UVs, the rasteriser kernel, gutters and seams."""

import numpy as np
import pytest

from gi.atlas.dilate import dilate
from gi.atlas.raster import build_atlases, overlapping_texels, rasterize
from gi.atlas.seams import find_seams
from gi.atlas.uv import AtlasLayout, UVSettings, lightmap_layouts
from gi.core.errors import GiError
from gi.scene.builtin import builtin_names, load_builtin
from gi.scene.file import load_scene
from gi.scene.model import Material, Mesh, Scene

from gi_cli import run_gi
from gltf_builder import GltfBuilder

F32 = np.finfo(np.float32).eps


@pytest.fixture(scope="module")
def atlases(rt):
    out = {}
    for name in builtin_names():
        scene = load_builtin(f"builtin:{name}")
        out[name] = (scene, build_atlases(rt, scene, UVSettings(resolution=256))[0])
    return out


def _uv_area(uv):
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    return 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


@pytest.mark.parametrize("name", builtin_names())
def test_every_triangle_larger_than_a_texel_gets_one(atlases, name):
    scene, atlas = atlases[name]
    big = np.nonzero(_uv_area(atlas.layout.uv) > 1.0)[0]
    owned = np.zeros(len(atlas.layout.uv), bool)
    owned[atlas.triangle[atlas.mask]] = True
    assert owned[big].all()


@pytest.mark.parametrize("name", builtin_names())
def test_samples_lie_on_their_triangle(atlases, name):
    from gi.atlas.raster import triangle_arrays

    scene, atlas = atlases[name]
    pos, _, _ = triangle_arrays(scene, atlas.layout)
    tri = atlas.triangle[atlas.mask]
    w = atlas.bary[atlas.mask].astype(float)
    assert np.all(w >= -1e-6) and np.allclose(w.sum(axis=1), 1.0, atol=1e-5)
    # float64 point from the same barycentrics: the float32 sample is within 1e-5 of the size
    p = np.einsum("nk,nkc->nc", w, pos[tri])
    assert np.abs(atlas.position[atlas.mask] - p).max() <= 1e-5 * scene.size


@pytest.mark.parametrize("name", builtin_names())
def test_normals_are_unit_and_outputs_finite(atlases, name):
    _, atlas = atlases[name]
    n = atlas.normal[atlas.mask]
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=4 * F32)
    for plane in (atlas.position, atlas.normal, atlas.albedo, atlas.emission, atlas.coverage):
        assert np.all(np.isfinite(plane))
    assert overlapping_texels(atlas) == 0


def test_coverage_is_the_exact_clipped_area(atlases):
    # Independent float64 reference: shapely's polygon intersection, texel by texel.
    from shapely.geometry import Polygon, box

    _, atlas = atlases["sphere-interior"]
    uv = atlas.layout.uv
    rng = np.random.default_rng(0)
    ys, xs = np.nonzero(atlas.coverage > 0)
    pick = rng.choice(len(ys), 150, replace=False)
    lo, hi = uv.min(axis=1), uv.max(axis=1)
    for y, x in zip(ys[pick], xs[pick]):
        near = np.nonzero((lo[:, 0] <= x + 1) & (hi[:, 0] >= x) & (lo[:, 1] <= y + 1)
                          & (hi[:, 1] >= y))[0]
        exact = sum(Polygon(uv[t]).intersection(box(x, y, x + 1, y + 1)).area for t in near)
        # fixed point 1/65536 per triangle (<= len(near) of them) plus float32 clipping
        assert abs(atlas.coverage[y, x] - exact) <= len(near) / 65536 + 1e-5


def test_rasterising_is_deterministic(rt, atlases):
    scene, atlas = atlases["cornell"]
    again = rasterize(rt, scene, atlas.layout)
    for a, b in ((atlas.triangle, again.triangle), (atlas.position, again.position),
                 (atlas.coverage, again.coverage)):
        assert np.array_equal(a, b)


def _scene_with_uvs(uv1, faces, positions):
    mesh = Mesh("m", np.asarray(positions, float), np.asarray(faces), np.tile([0.0, 1, 0],
                (len(positions), 1)), 0, uv1=np.asarray(uv1, float))
    return Scene("t", [mesh], [Material("w", np.full(3, 0.5), np.zeros(3))])


def test_slivers_get_texels(rt):
    # a triangle 0.02 texels wide still gets every texel it crosses
    positions = [[0, 0, 0], [1, 0, 0], [1, 0, 0.001]]
    uv1 = [[0.1, 0.5], [0.9, 0.5], [0.9, 0.5 + 0.02 / 64]]
    scene = _scene_with_uvs(uv1, [[0, 2, 1]], positions)
    atlas = build_atlases(rt, scene, UVSettings(resolution=64))[0]
    assert atlas.layout.method == "texcoord1"
    crossed = set(range(int(0.1 * 64), int(0.9 * 64) + 1))
    got = set(np.nonzero(atlas.mask.any(axis=0))[0])
    assert crossed <= got


def test_given_uvs_outside_or_overlapping_are_reunwrapped(rt):
    positions = [[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]]
    faces = [[0, 2, 1], [0, 3, 2]]
    outside = _scene_with_uvs([[0, 0], [2, 0], [2, 1], [0, 1]], faces, positions)
    lay = lightmap_layouts(outside, UVSettings(resolution=64))[0]
    assert lay.method == "xatlas" and any("outside [0, 1]" in w for w in lay.warnings)
    # both triangles on the same UV triangle: overlapping, found by the rasteriser
    overlapping = _scene_with_uvs([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.9, 0.1]], faces,
                                  positions)
    atlas = build_atlases(rt, overlapping, UVSettings(resolution=64))[0]
    assert atlas.layout.method == "xatlas"
    assert any("overlapping" in w for w in atlas.layout.warnings)
    assert overlapping_texels(atlas) == 0


def test_texcoord1_from_gltf_is_used(rt, tmp_path):
    g = GltfBuilder()
    pos = [[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]]
    uv1 = [[0.0, 0.0], [0.5, 0.0], [0.5, 0.5], [0.0, 0.5]]
    g.node(mesh=g.mesh([g.primitive(pos, [[0, 2, 1], [0, 3, 2]], [[0, 1, 0]] * 4, uv1=uv1)]))
    path = tmp_path / "uv1.gltf"
    path.write_text(g.gltf())
    scene = load_scene(path)
    atlas = build_atlases(rt, scene, UVSettings(resolution=32))[0]
    assert atlas.layout.method == "texcoord1"
    assert atlas.mask[:16, :16].all() and not atlas.mask[16:, :].any()


def test_dilation_fills_the_gutter_and_keeps_texels(rt, atlases):
    _, atlas = atlases["cornell"]
    image, mask = dilate(atlas.albedo, atlas.mask, 2)
    assert np.array_equal(image[atlas.mask], atlas.albedo[atlas.mask])
    # every texel within 2 (chessboard distance) of a filled one is filled now
    from scipy.ndimage import binary_dilation

    assert np.array_equal(mask, binary_dilation(atlas.mask, np.ones((3, 3)), iterations=2))
    # so each bilinear tap of a filled texel's neighbourhood reads a filled texel
    assert np.all(binary_dilation(atlas.mask, np.ones((3, 3))) <= mask)


@pytest.mark.parametrize("chunk", [None, 7])
def test_dilation_steps_take_the_mean_of_their_filled_neighbours(atlases, monkeypatch, chunk):
    """Against the definition step by step over the whole image in float64: each step gives
    every empty texel with filled 8-neighbours their mean. A float32 mean of at most 8 values
    is within 9 x 2^-24 of the largest |value|, and a mean passes an earlier step's error on
    without growing it: after s steps, s x 9 x 2^-24 x max |value|. `chunk`: a ring's texels
    gathered 7 at a time (a big atlas's rings go in pieces), the same images bit for bit."""
    import gi.atlas.dilate as dilate_module

    if chunk:
        monkeypatch.setattr(dilate_module, "SPREAD_CHUNK", chunk)
    _, atlas = atlases["cornell"]
    rng = np.random.default_rng(7)
    image = rng.normal(size=atlas.mask.shape + (3,)).astype(np.float32)
    steps = 3
    got, reached = dilate(image, atlas.mask, steps)
    want = np.where(atlas.mask[..., None], image, 0).astype(np.float64)
    filled = atlas.mask.copy()
    h, w = filled.shape
    for _ in range(steps):
        total, count = np.zeros_like(want), np.zeros(filled.shape)
        pv, pf = np.pad(want, ((1, 1), (1, 1), (0, 0))), np.pad(filled, 1)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dy or dx:
                    f = pf[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
                    total += pv[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] * f[..., None]
                    count += f
        ring = ~filled & (count > 0)
        want[ring] = total[ring] / count[ring][:, None]
        filled = filled | ring
    assert np.array_equal(reached, filled)
    assert np.array_equal(got[atlas.mask], image[atlas.mask])
    assert np.abs(got - want).max() <= steps * 9 * 2.0 ** -24 * np.abs(image).max()
    if chunk:
        monkeypatch.undo()
        assert np.array_equal(got, dilate(image, atlas.mask, steps)[0])


def test_seams_join_the_same_3d_edge(atlases):
    from gi.atlas.raster import triangle_arrays

    scene, atlas = atlases["furnace"]
    seams = find_seams(*triangle_arrays(scene, atlas.layout)[:2], atlas.layout, scene.size)
    assert len(seams) > 0
    pos, _, _ = triangle_arrays(scene, atlas.layout)
    uv = atlas.layout.uv

    def world(tri, uv_pts):  # map UV end points back to 3D through each triangle
        out = []
        for t, p in zip(tri, uv_pts):
            corners = uv[t]
            k = [np.argmin(np.abs(corners - q).sum(axis=1)) for q in p]
            out.append(pos[t][k])
        return np.array(out)

    assert np.allclose(world(seams.tri_a, seams.uv_a), world(seams.tri_b, seams.uv_b),
                       atol=1e-9)


def test_absurd_atlas_is_refused_before_allocating(rt):
    layout = AtlasLayout(16384, 16384, np.zeros(1, int), np.zeros(1, int),
                         np.zeros((1, 3, 2)), np.zeros(1, int), "xatlas")
    scene = load_builtin("builtin:plane-sky")
    with pytest.raises(GiError, match="lower UVSettings.texel_density or UVSettings.resolution"):
        rasterize(rt, scene, layout)


def test_bad_uv_settings():
    with pytest.raises(GiError, match="padding"):
        UVSettings(padding=1).check()
    with pytest.raises(GiError, match="resolution"):
        UVSettings(resolution=10**6).check()
    with pytest.raises(GiError, match="UVSettings.texel_density"):
        UVSettings(texel_density=-1).check()


def test_atlas_and_info_commands(tmp_path):
    import json

    out = tmp_path / "atlas"
    r = run_gi("atlas", "builtin:cornell", "-o", str(out), "--resolution", "128", timeout=300)
    assert r.returncode == 0, r.stderr
    for name in ("position", "normal", "albedo", "emission", "triangle", "coverage"):
        assert (out / f"{name}.exr").is_file()
    assert (out / "charts.png").is_file()
    record = json.loads((out / "atlas.json").read_text())["atlases"][0]
    assert record["width"] == record["height"] == 128 and record["charts"] > 0
    r = run_gi("info", "builtin:room", timeout=300)
    assert r.returncode == 0 and "5468 static, 2496 dynamic" in r.stdout
    assert "directional 'sun' 60000 lx" in r.stdout
    r = run_gi("atlas", "builtin:cornell", "-o", str(out), "--resolution", "999999", timeout=300)
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "resolution" in r.stderr


def _crash_first_time(flag_file):
    import os
    import signal
    from pathlib import Path

    flag = Path(flag_file)
    if not flag.exists():
        flag.write_text("crashed once")
        os.kill(os.getpid(), signal.SIGKILL)
    return 42


def _always_crash():
    import os
    import signal

    os.kill(os.getpid(), signal.SIGKILL)  # a SIGSEGV handler (pytest's faulthandler) can't stop it


def test_a_crashing_unwrapper_is_run_again_then_refused_in_one_line(tmp_path):
    # xatlas 0.0.11 segfaults in about 1 in 600 generate() calls: gi runs it in a child
    from gi.core.isolate import run_isolated

    assert run_isolated(_crash_first_time, str(tmp_path / "flag")) == 42
    with pytest.raises(GiError, match="crashed 2 times in a row"):
        run_isolated(_always_crash, what="the test", attempts=2)
    with pytest.raises(ValueError):  # an exception in the child is raised here
        run_isolated(int, "not a number")
