"""Directional lightmaps: L1 SH of each texel's incident light (issue 32, gi.sh.lightmap).

The oracles are closed forms computed here in float64, not gi's reconstruction:
- a point on a plane under a uniform sky of radiance L: E(n') = pi L (1 + cos g) / 2 for a
  normal n' at g from the plane's (the sky above the plane, the plane's own side below);
- a sun of irradiance I along l: E(n') = I max(n' . l, 0) (nothing occludes the plane).

What L1 with the bake's L00 (E at the own normal n, docs/conventions.md) must give:
E_sh(n') = E + (n' - n) . V / 2, V the measured irradiance vector. For the sky V = pi L n, so
E_sh is exact for every n'; for the sun V = I l and E_sh - E_exact = I (n . l - n' . l) / 2
(n' . l >= 0): half the flat lightmap's error I (n . l - n' . l), the L1 truncation bound.

Sampling: the cosine estimator brings pi L per sample along n exactly, so only V's part across
n is noisy. Sample j adds pi L tbar_j (cos phi_j t + sin phi_j b) / N, tbar_j the mean of
tan(theta) over its stratum of u = sin^2(theta), N (F(b) - F(a)) with F(u) = asin(sqrt u) -
sqrt(u (1 - u)) (integrated here in float64). With phi uniform each component has variance
(pi L)^2 sum_j tbar_j^2 / (2 N^2) (stratification lowers it), so the error of E_sh(n'),
(n' - n) . dV / 2, has sigma <= sin(g) sigma_V / 2: each pixel within 5 sigma (a chance under
1e-6 a pixel). lightmap_sh.exr holds half floats: each coefficient within 2^-11 of itself.
"""

import io
from math import asin, cos, pi, radians, sin, sqrt

import numpy as np
import pytest
from PIL import Image

from gi.atlas.dilate import gutter_rings
from gi.bake import BakeSettings, bake
from gi.bake.post import atlas_image
from gi.output.folder import BakeFolder
from gi.output.sample import irradiance_at
from gi.output.write import write_bake_outputs
from gi.scene.builtin import load_builtin
from gi.scene.glb import split_glb
from gi.scene.model import Environment, Light, Material, Mesh, Scene
from gi.core.errors import SettingError
from gi.sh.lightmap import Y00, from_mono, irradiance, irradiance_nonlinear, to_mono, vector_of

from gi_cli import run_gi
from validator import validate

SKY = 0.3  # radiance of the uniform sky
SUN = 2.0  # irradiance of the sun, normal to it
DIRECTIONS = 256
HALF = 2.0 ** -11  # half float's relative rounding


def plane_scene(sun_elevation: float | None, sky: float) -> Scene:
    """A black 2 m square floor at y = 0 under a sun at `sun_elevation` degrees (azimuth
    toward -x) and a uniform sky."""
    p = np.array([[-1, 0, -1], [-1, 0, 1], [1, 0, 1], [1, 0, -1.0]])
    floor = Mesh("floor", p, np.array([[0, 1, 2], [0, 2, 3]]), np.tile([0, 1.0, 0], (4, 1)), 0)
    lights = []
    if sun_elevation is not None:
        el = radians(sun_elevation)
        lights = [Light("directional", np.ones(3), SUN, np.zeros(3),
                        -np.array([cos(el), sin(el), 0.0]), angular_diameter=0.0)]
    env = Environment("constant", color=np.full(3, sky)) if sky > 0 else Environment()
    return Scene("plane", [floor], [Material("black", np.zeros(3), np.zeros(3))], lights,
                 environment=env)


def tangential_sigma(n: int, radiance: float) -> float:
    """sigma of one component of V across the normal, for a uniform sky (module comment)."""
    f = [asin(sqrt(u)) - sqrt(u * (1 - u)) for u in np.arange(n + 1) / n]
    tbar = n * np.diff(f)
    return pi * radiance * sqrt(float(np.sum(tbar ** 2)) / 2) / n


def bump_normals(xz: np.ndarray, amplitude: float = 0.04, wavelength: float = 0.5):
    """Unit normals of the height field h = a sin(kx) sin(kz) (a normal map of round bumps)."""
    k = 2 * pi / wavelength
    hx = amplitude * k * np.cos(k * xz[:, 0]) * np.sin(k * xz[:, 1])
    hz = amplitude * k * np.sin(k * xz[:, 0]) * np.cos(k * xz[:, 1])
    n = np.stack([-hx, np.ones(len(xz)), -hz], axis=1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def exact(normals: np.ndarray, sun_dir: np.ndarray | None, sky: float) -> np.ndarray:
    """The closed forms above, (n,) per normal."""
    e = pi * sky * (1 + normals[:, 1]) / 2
    if sun_dir is not None:
        e = e + SUN * np.maximum(normals @ sun_dir, 0)
    return e


def interior_texels(r):
    """Indices (into the bake's texels) and positions of texels 0.1 m inside the floor."""
    pos = r.samples.position.astype(float)
    keep = np.all(np.abs(pos[:, [0, 2]]) < 0.9, axis=1)
    return np.flatnonzero(keep), pos[keep]


@pytest.fixture(scope="module")
def bump_bake(tmp_path_factory, rt):
    """The floor under a sun at 45 degrees and a sky, directional, written to a bake folder."""
    out = tmp_path_factory.mktemp("directional") / "bake"
    r = bake(rt, plane_scene(45, SKY), BakeSettings(resolution=64, directions=DIRECTIONS,
                                                    directional="sh"))
    write_bake_outputs(rt, r, out, preview=False)
    return out, r


def test_a_normal_mapped_plane_is_lit_within_the_l1_bound(bump_bake):
    out, r = bump_bake
    rng = np.random.default_rng(5)
    xz = rng.uniform(-0.8, 0.8, (4000, 2))
    pts = np.stack([xz[:, 0], np.zeros(len(xz)), xz[:, 1]], axis=1)
    normals = bump_normals(xz)
    got = irradiance_at(out, pts, normals)
    assert got.for_normals and np.all(got.off_surface < 1e-3)
    e_sh = got.e[:, 0].astype(float)
    el = radians(45)
    l = np.array([cos(el), sin(el), 0.0])
    truth = exact(normals, l, SKY)
    n_dot_l, np_dot_l = sin(el), normals @ l
    sin_g = np.sqrt(1 - normals[:, 1] ** 2)
    e_flat = SUN * n_dot_l + pi * SKY
    # the half-float file: each coefficient within HALF of itself (E0 + |V| / 2 for the L1 ones)
    v_len = np.hypot(SUN * cos(el), SUN * sin(el) + pi * SKY)
    rounding = HALF * ((e_flat - v_len * n_dot_l / 2) + v_len / 2 * np.sqrt(3)) + 1e-6 * e_flat
    bound = SUN / 2 * np.abs(n_dot_l - np_dot_l) + 5 * sin_g * \
        tangential_sigma(DIRECTIONS, SKY) / 2 + rounding
    err = np.abs(e_sh - truth)
    assert np.all(err <= bound), (err - bound).max()
    flat_err = np.abs(irradiance_at(out, pts).e[:, 0] - truth)
    print(f"normal-mapped plane, |E - exact| / exact: L1 SH mean {np.mean(err / truth):.4f} "
          f"max {np.max(err / truth):.4f}; flat mean {np.mean(flat_err / truth):.4f} max "
          f"{np.max(flat_err / truth):.4f}")
    assert np.mean(err) < 0.6 * np.mean(flat_err)  # the sun's half and the sky's whole part


def test_a_uniform_sky_is_exact_for_every_normal(rt):
    r = bake(rt, plane_scene(None, SKY), BakeSettings(resolution=32, directions=DIRECTIONS,
                                                      directional="sh"))
    index, _ = interior_texels(r)
    sh = r.lightmaps.sh[r.atlas.mask][index]
    # the coefficients: V = pi L n, L00 = (E - n . V / 2) / (pi Y00) with E = pi L
    v = vector_of(sh)[..., 0]
    sigma = tangential_sigma(DIRECTIONS, SKY)
    assert np.all(np.abs(v[:, 1] - pi * SKY) <= 1e-5 * pi * SKY)  # along n: E, sample by sample
    assert np.all(np.abs(v[:, [0, 2]]) <= 5 * sigma)
    assert np.allclose(sh[:, 0, 0], pi * SKY / 2 / (pi * Y00), rtol=1e-5)
    for tilt in (0, 20, 45, 80, 120, 180):
        g = radians(tilt)
        for phi in (0.0, 1.0, 2.5):
            n = np.array([sin(g) * cos(phi), cos(g), sin(g) * sin(phi)])
            e = irradiance(sh, np.tile(n, (len(sh), 1)))[:, 0]
            want = pi * SKY * (1 + cos(g)) / 2
            assert np.all(np.abs(e - want) <= 5 * sin(g) * sigma / 2 + 1e-5 * pi * SKY), tilt


def test_a_sun_at_45_degrees_tilting_the_normal_30_degrees(rt):
    r = bake(rt, plane_scene(45, 0.0), BakeSettings(resolution=32, directions=16,
                                                    directional="sh"))
    index, _ = interior_texels(r)
    sh = r.lightmaps.sh[r.atlas.mask][index]
    own = np.tile([0, 1.0, 0], (len(sh), 1))
    up = irradiance(sh, own)[:, 0]
    assert np.allclose(up, SUN * sin(radians(45)), rtol=1e-5)
    exact_ratio = {+1: cos(radians(15)) / sin(radians(45)),  # 1.366: toward the sun
                   -1: cos(radians(75)) / sin(radians(45))}  # 0.366: away from it
    for side in (+1, -1):
        g = radians(30) * side  # toward the sun: the normal leans to +x, where the sun is
        n = np.tile([sin(g), cos(g), 0.0], (len(sh), 1))
        linear = irradiance(sh, n)[:, 0] / up
        # eq. 8 in l <= 1 with the bake's L00: 1/2 + n' . l / (2 n . l)
        assert np.allclose(linear, 0.5 + exact_ratio[side] / 2, rtol=1e-5)
        nonlinear = irradiance_nonlinear(sh, n, own)[:, 0] / up
        assert np.all(np.abs(nonlinear - exact_ratio[side]) <
                      np.abs(linear - exact_ratio[side]))
        print(f"tilt {30 * side:+d} deg: exact {exact_ratio[side]:.3f}x, linear L1 "
              f"{linear.mean():.3f}x, non-linear L1 {nonlinear.mean():.3f}x")
    assert (irradiance(sh, np.tile([sin(radians(30)), cos(radians(30)), 0], (len(sh), 1)))[:, 0]
            > up).all()


@pytest.mark.parametrize("mode", ["sh", "monosh"])
@pytest.mark.parametrize("spec, changes", [
    ("builtin:cornell", {}),  # an area light, coloured walls, contacts, the sparse gather
    ("builtin:room", {"bounces": 2}),  # sun, sky through a window, leak guard, seams stitched
    ("builtin:sphere-interior?subdivisions=2", {"indirect_spacing": 1}),  # curved, closed
])
def test_the_sh_gives_the_flat_lightmap_back_at_its_own_normal(rt, mode, spec, changes):
    r = bake(rt, load_builtin(spec), BakeSettings(resolution=64, directions=32,
                                                  directional=mode, **changes))
    sh = r.lightmaps.sh
    assert np.isfinite(sh).all()
    normal = atlas_image(r.atlas, r.samples, r.samples.normal,
                         gutter_rings(r.atlas.mask, r.settings.padding))
    normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-30)
    m = r.atlas.mask
    own = irradiance(sh[m], normal[m])
    flat = r.lightmaps.lightmap[m]
    # float32 coefficients: E0 + n . V / 2 from two terms each rounded to 2^-24 of itself
    scale = np.pi * Y00 * np.abs(sh[m][:, 0]) + np.linalg.norm(vector_of(sh[m]), axis=-2)
    assert np.all(np.abs(own - flat) <= 4 * 2.0 ** -24 * scale + 1e-30)
    if mode == "monosh":  # what the file holds loses nothing more
        assert np.allclose(from_mono(to_mono(sh[m])), sh[m], rtol=1e-5,
                           atol=1e-6 * np.abs(sh[m]).max())


def test_a_flat_bake_keeps_no_vector_and_says_nothing_new(rt):
    r = bake(rt, load_builtin("builtin:cornell"), BakeSettings(resolution=32, directions=8))
    assert r.irradiance_vector is None and r.lightmaps.sh is None
    assert all(p.name != "directional" for p in r.plan.passes)


def test_the_file_the_cli_and_the_api_agree(tmp_path, bump_bake):
    out, r = bump_bake
    folder = BakeFolder(out)
    sh, mode = folder.sh()
    assert mode == "sh" and folder.report()["directional"]["pixel_type"] == "half"
    m = r.atlas.mask
    ref = r.lightmaps.sh[m]
    assert np.all(np.abs(sh[m] - ref) <= HALF * np.abs(ref) + 1e-7)
    pts = tmp_path / "p.csv"
    pts.write_text("x,y,z,nx,ny,nz\n0.1,0,0.2,0,1,0\n0.1,0,0.2,0.5,0.866025,0\n"
                   "-0.3,0,0.4,-0.5,0.866025,0\n")
    cli = run_gi("sample", out, "--points", pts)
    assert cli.returncode == 0 and not cli.stderr.strip(), cli.stderr
    header, *rows = cli.stdout.strip().splitlines()
    assert header == "x,y,z,nx,ny,nz,E_r,E_g,E_b"
    got = np.array([[float(v) for v in row.split(",")] for row in rows])
    api = irradiance_at(out, got[:, :3], got[:, 3:6]).e
    assert np.allclose(got[:, 6:], api, rtol=1e-5)  # printed to 6 digits
    assert got[1, 6] > got[0, 6] > got[2, 6]  # toward the sun, upright, away from it


def test_normals_without_a_directional_bake_are_said_once(tmp_path, rt):
    out = tmp_path / "flat"
    r = run_gi("bake", "builtin:cornell", "-o", out, "--resolution", 32, "--directions", 4,
               "--bounces", 0, "--quiet")
    assert r.returncode == 0, r.stderr
    (tmp_path / "n.csv").write_text("0.2,0,0.2,1,0,0\n0.3,0,0.3,0,1,0\n")
    (tmp_path / "p.csv").write_text("0.2,0,0.2\n0.3,0,0.3\n")
    with_n = run_gi("sample", out, "--points", tmp_path / "n.csv")
    plain = run_gi("sample", out, "--points", tmp_path / "p.csv")
    assert with_n.returncode == 0 and with_n.stderr.count("no directional lightmap") == 1
    assert len(with_n.stderr.strip().splitlines()) == 1
    e_n = [line.split(",")[6:] for line in with_n.stdout.splitlines()[1:]]
    e_p = [line.split(",")[3:] for line in plain.stdout.splitlines()[1:]]
    assert e_n == e_p  # the surface's own normal
    for bad, why in (("0.2,0,0.2,0,0,0\n", "normal is zero"),
                     ("0.2,0,0.2,1\n", "expected x,y,z or x,y,z,nx,ny,nz numbers"),
                     ("0.2,0,0.2,0,1,0\n0.3,0,0.3\n", "expected x,y,z,nx,ny,nz numbers")):
        (tmp_path / "bad.csv").write_text(bad)
        r = run_gi("sample", out, "--points", tmp_path / "bad.csv")
        assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert why in r.stderr, r.stderr


def test_a_bad_mode_is_one_line(tmp_path):
    r = run_gi("bake", "builtin:cornell", "--directional", "rnm", "-o", tmp_path / "x")
    assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "rnm" in r.stderr
    with pytest.raises(SettingError, match="BakeSettings.directional"):
        BakeSettings(directional="rnm").check()


@pytest.mark.parametrize("mode", ["sh", "monosh"])
def test_baked_glb_carries_the_coefficients_and_stays_valid(tmp_path, mode):
    out = tmp_path / mode
    r = run_gi("bake", "builtin:cornell", "-o", out, "--resolution", 64, "--directions", 16,
               "--directional", mode, "--no-preview", "--quiet")
    assert r.returncode == 0, r.stderr
    issues = validate(out / "baked.glb")
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]
    tree, blob = split_glb((out / "baked.glb").read_bytes())
    folder = BakeFolder(out)
    sh, _ = folder.sh()
    want = {"sh": {"L00": sh[..., 0, :], "L1m1": sh[..., 1, :], "L10": sh[..., 2, :],
                   "L11": sh[..., 3, :]},
            "monosh": {"L00": sh[..., 0, :], "L1": to_mono(sh)[..., 3:]}}[mode]
    mask = folder.image("chart") >= 0
    blocks = [m["extras"]["gi"]["directional"] for m in tree["materials"]
              if "MSFT_lightmap" in m.get("extensions", {})]
    assert blocks and all(b["mode"] == mode and b["texCoord"] == 1 for b in blocks)
    for name, values in want.items():
        ref = blocks[0]["coefficients"][name]
        tex = tree["textures"][ref["index"]]
        view = tree["bufferViews"][tree["images"][tex["source"]]["bufferView"]]
        start = view.get("byteOffset", 0)
        q = np.asarray(Image.open(io.BytesIO(blob[start:start + view["byteLength"]])),
                       np.float64) / 255
        decoded = (2 * q[..., :3] - 1) * q[..., 3:] * ref["range"]  # docs/consume.md
        # rgb rounded to 1/255 of the span 2 a range; the EXR beside it in half floats
        bound = q[..., 3:] * ref["range"] / 255 * (1 + 1e-6) + HALF * np.abs(values)
        assert np.all(np.abs(decoded - values)[mask] <= bound[mask] + 1e-7), name


@pytest.mark.parametrize("elevation, sky", [(0.5, 0.0),  # a sun at the horizon's edge
                                            (-10.0, 0.0),  # a sun below the plane: E = 0, V = 0
                                            (89.9, 1e-30)])  # overhead, a sky near underflow
def test_hard_lighting_keeps_the_coefficients_finite(rt, elevation, sky):
    r = bake(rt, plane_scene(elevation, sky), BakeSettings(resolution=32, directions=16,
                                                           directional="sh"))
    sh = r.lightmaps.sh[r.atlas.mask]
    assert np.isfinite(sh).all()
    own = np.tile([0, 1.0, 0], (len(sh), 1))
    flat = r.lightmaps.lightmap[r.atlas.mask]
    scale = np.pi * Y00 * np.abs(sh[:, 0]) + np.linalg.norm(vector_of(sh), axis=-2)
    assert np.all(np.abs(irradiance(sh, own) - flat) <= 4 * 2.0 ** -24 * scale + 1e-37)
    for n in ([1.0, 0, 0], [0, -1.0, 0], [0.6, 0.8, 0]):
        for e in (irradiance(sh, np.tile(n, (len(sh), 1))),
                  irradiance_nonlinear(sh, np.tile(n, (len(sh), 1)), own)):
            assert np.isfinite(e).all() and (e >= 0).all()
