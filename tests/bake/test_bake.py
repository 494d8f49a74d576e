"""The GI bake against closed forms: integrating sphere, furnace, point light, sky; the Cornell
box's plausibility; determinism; eq. 11 against cosine sampling."""

from math import pi

import numpy as np
import pytest

from gi.atlas.raster import triangle_arrays
from gi.bake import BakeSettings, bake
from gi.core.color import LUMINANCE
from gi.core.errors import GiError
from gi.scene.builtin import load_builtin
from gi.scene.model import Environment

from gi_cli import run_gi, run_gi_all, run_view


def _bake(rt, spec, all_effects=False, **kw):
    """Bake a built-in; `all_effects` turns off the plan's shortcuts so rays are traced."""
    from gi.bake.plan import make_plan

    settings = dict(resolution=64, directions=64, bounces=0)
    settings.update(kw)
    scene, s = load_builtin(spec), BakeSettings(**settings)
    return bake(rt, scene, s, plan=make_plan(scene, s, all_effects))


@pytest.mark.parametrize("rho", [0.5, 0.9])
def test_integrating_sphere_converges_to_le_over_one_minus_rho(rt, rho):
    r = _bake(rt, f"builtin:sphere-interior?albedo={rho}&emission=1&subdivisions=2", bounces="auto")
    assert r.converged
    # Every gather ray hits the sphere, and on a sphere cos cos / d^2 = 1/(4R^2), so the
    # estimate has no variance; what remains is the tolerance (1e-3) and texel sampling.
    assert np.abs(r.radiance / (1 / (1 - rho)) - 1).max() < 0.02


@pytest.mark.parametrize("bounces", [0, 1, 3])
def test_integrating_sphere_truncated_sum(rt, bounces):
    rho = 0.5
    r = _bake(rt, f"builtin:sphere-interior?albedo={rho}&emission=1&subdivisions=2", bounces=bounces,
              light_samples=64)
    # bounces counts indirect bounces; the direct pass is light's first bounce, so light has
    # bounced k = bounces + 1 times: L = Le (1 - rho^(k+1)) / (1 - rho).
    k = bounces + 1
    expected = (1 - rho ** (k + 1)) / (1 - rho)
    # The area-light samples are noisy on a faceted sphere (cos cos / d^2 is 1/(4R^2) only on
    # a true one): each texel within 5 of its reported standard errors (a 1-in-3.5-million
    # event per texel for a normal error) plus 0.2% for the facets; the mean within 0.5%.
    se = rho * r.std_error / pi
    assert np.all(np.abs(r.radiance[:, 0] - expected) <= 5 * se + 0.002 * expected)
    assert abs(r.radiance.mean() / expected - 1) < 0.005


def test_furnace(rt):
    from gi.bake.plan import make_plan

    scene = load_builtin("builtin:furnace?albedo=0.8&radiance=1.5")
    settings = BakeSettings(resolution=64, directions=64, bounces=2)
    r = bake(rt, scene, settings, plan=make_plan(scene, settings, all_effects=True))
    # a convex object sees only the uniform sky: E = pi L, every ray a miss (no variance)
    assert np.abs(r.irradiance / (pi * 1.5) - 1).max() < 1e-5
    assert np.all(r.std_error < 1e-5)


def test_point_light_over_a_plane(rt):
    intensity, h = 100.0, 2.0
    r = _bake(rt, f"builtin:plane-sky?light=point&intensity={intensity}&height={h}",
              resolution=96)
    from gi.bake.samples import ray_offset

    p = r.samples.position.astype(float)
    rr = np.hypot(p[:, 0], p[:, 2])
    hh = h - ray_offset(r.scene, r.samples)  # rays leave from just above the plane
    exact = intensity * hh / (hh * hh + rr * rr) ** 1.5
    # a shadow ray per texel and no other light: the estimate is exact (the report's error
    # is 0), so the bound is float32 arithmetic on the texel's own sample point
    assert np.all(r.std_error == 0)
    assert np.abs(r.irradiance[:, 0] / exact - 1).max() < 1e-4


def test_sun_and_sky_over_a_plane(rt):
    r = _bake(rt, "builtin:plane-sky?light=sun&irradiance=3&elevation=30")
    assert np.allclose(r.irradiance, 3 * np.sin(np.radians(30)), rtol=1e-5)
    # an upward plane under a uniform upper-hemisphere sky: E = pi L. Sampled by the gather
    # (all effects on), every cosine ray sees L: exact to float32
    from gi.bake.plan import make_plan

    scene = load_builtin("builtin:plane-sky?light=sky&radiance=2")
    settings = BakeSettings(resolution=64, directions=64, bounces=0)
    r = bake(rt, scene, settings, plan=make_plan(scene, settings, all_effects=True))
    assert np.allclose(r.irradiance, 2 * pi, rtol=1e-5)
    # planned, through the sky's SH (lmax 1 is exact for it) on a 512-row equirect: the
    # midpoint quadrature errs by ~(pi/512)^2/24 relative, well under 1e-4
    r = _bake(rt, "builtin:plane-sky?light=sky&radiance=2")
    assert r.plan.environment == "sh" and r.rays["gather"] == 0
    assert np.allclose(r.irradiance, 2 * pi, rtol=1e-4)


def test_uniform_sphere_estimator_agrees_with_cosine(rt):
    # Paper eq. 11 (uniform directions, E = 4 pi/N sum L max(n.w, 0)) and cosine sampling
    # (E = pi/N sum L) estimate the same integral: on the sky-lit plane the cosine estimate
    # is exact and the uniform one scatters around it.
    cos = _bake(rt, "builtin:plane-sky?light=sky&radiance=1", True, estimator="cosine")
    uni = _bake(rt, "builtin:plane-sky?light=sky&radiance=1", True, estimator="uniform")
    e = uni.irradiance @ LUMINANCE
    se_mean = np.sqrt(np.sum(uni.std_error ** 2)) / len(e)
    assert abs(e.mean() - pi) < 4 * se_mean + 1e-6
    assert np.allclose(cos.irradiance, pi, rtol=1e-5)
    # the per-texel errors the report estimates are real: ~95% within 2 SE
    assert np.mean(np.abs(e - pi) <= 2 * uni.std_error) > 0.9


@pytest.fixture(scope="module")
def cornell(rt):
    return bake(rt, load_builtin("builtin:cornell"),
                BakeSettings(resolution=128, directions=128, bounces=3))


def test_cornell_is_finite_and_bleeds_colour(cornell):
    r = cornell
    assert np.all(np.isfinite(r.irradiance)) and np.all(r.irradiance >= 0)
    scene, layout = r.scene, r.atlas.layout
    floor = [i for i, m in enumerate(scene.meshes) if m.name == "floor"][0]
    tri = r.atlas.triangle.ravel()[r.samples.texel]
    on_floor = layout.mesh_ids[tri] == floor
    x = r.samples.position[:, 0]
    near_red = on_floor & (x > 0.50)  # the red wall is at x = 0.55
    near_green = on_floor & (x < 0.05)  # the green wall is at x = 0
    red_ratio = lambda s: (r.irradiance[s, 0] / r.irradiance[s, 1]).mean()  # noqa: E731
    assert red_ratio(near_red) > 1.15 * red_ratio(near_green)


def test_cornell_energy_is_below_what_the_light_allows(cornell):
    # Light power Phi = pi Le A; what all surfaces receive in total, summed over bounces, is
    # at most Phi (1 + rho + rho^2 + ...) <= Phi / (1 - rho_max) per channel.
    r = cornell
    scene, layout = r.scene, r.atlas.layout
    pos, _, mat = triangle_arrays(scene, layout)
    world = 0.5 * np.linalg.norm(np.cross(pos[:, 1] - pos[:, 0], pos[:, 2] - pos[:, 0]), axis=1)
    uv = layout.uv
    texels = 0.5 * np.abs((uv[:, 1, 0] - uv[:, 0, 0]) * (uv[:, 2, 1] - uv[:, 0, 1])
                          - (uv[:, 2, 0] - uv[:, 0, 0]) * (uv[:, 1, 1] - uv[:, 0, 1]))
    tri = r.atlas.triangle.ravel()[r.samples.texel]
    area = (world / np.maximum(texels, 1e-12))[tri] * r.atlas.coverage.ravel()[r.samples.texel]
    received = (r.irradiance * area[:, None]).sum(axis=0)
    light = next(m for m in scene.materials if m.emits)
    light_mesh = next(m for m in scene.meshes if scene.materials[m.material].emits)
    p = light_mesh.positions[light_mesh.faces]
    a_light = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    phi = pi * light.emission * a_light
    rho_max = max(m.albedo.max() for m in scene.materials if not m.emits)
    assert np.all(received < phi / (1 - rho_max))
    assert np.all(received > 0.3 * phi)  # and most of the light does land somewhere


def test_same_seed_same_lightmap(rt):
    a = _bake(rt, "builtin:cornell", bounces=1, directions=32, seed=7)
    b = _bake(rt, "builtin:cornell", bounces=1, directions=32, seed=7)
    c = _bake(rt, "builtin:cornell", bounces=1, directions=32, seed=8)
    assert np.array_equal(a.irradiance, b.irradiance)
    assert not np.array_equal(a.irradiance, c.irradiance)


def test_a_scene_without_light_is_refused(rt):
    scene = load_builtin("builtin:furnace")
    scene.environment = Environment("none")
    with pytest.raises(GiError, match="no light"):
        bake(rt, scene, BakeSettings(resolution=32))


def test_bad_settings(rt):
    for kw, words in (({"directions": 0}, "directions"), ({"bounces": -1}, "bounces"),
                      ({"bounces": "lots"}, "bounces"), ({"estimator": "x"}, "estimator"),
                      ({"resolution": 10 ** 6}, "resolution")):
        with pytest.raises(GiError, match=words):
            BakeSettings(**kw).check()


def test_tiny_and_huge_scenes_bake_alike(rt):
    # the same furnace at 1 mm and at 10 km: self-intersection offsets scale with the scene
    from gi.bake.plan import make_plan

    results = []
    for scale in (1e-3, 1e4):
        scene = load_builtin("builtin:furnace")
        for m in scene.meshes:
            m.positions = m.positions * scale
        settings = BakeSettings(resolution=64, directions=32, bounces=1)
        # every effect on, so rays are really traced from the scaled surfaces
        results.append(bake(rt, scene, settings, plan=make_plan(scene, settings, True)))
    for r in results:
        assert np.abs(r.irradiance / pi - 1).max() < 1e-4  # no acne: every ray escapes


def test_a_micrometre_cornell_box_bakes_as_the_metre_one(rt):
    """Radiometry does not depend on scale (L is per area and solid angle): the Cornell box
    at 1e-6 of its size bakes the same E, the emitter's own texels included (reported 70% low
    at this scale once), with the same seeds, texels and rays."""
    by_scale = []
    for scale in (1.0, 1e-6):
        scene = load_builtin("builtin:cornell")
        for m in scene.meshes:
            m.positions = m.positions * scale
        by_scale.append(bake(rt, scene, BakeSettings(resolution=48, directions=32, bounces=1,
                                                     light_samples=32)))
    a, b = by_scale
    assert np.array_equal(a.samples.texel, b.samples.texel)
    light = a.atlas.layout.mesh_ids[a.atlas.triangle.ravel()[a.samples.texel]] == 5
    assert light.any()  # the emitter's own texels
    np.testing.assert_allclose(b.irradiance, a.irradiance, rtol=1e-3,
                               atol=1e-4 * a.irradiance.max())


def test_bake_command_writes_every_output(tmp_path):
    import json

    out = tmp_path / "bake"
    r = run_gi("bake", "builtin:cornell", "-o", str(out), "--resolution", "64", "--directions",
               "16", "--bounces", "1", "--light-samples", "4", timeout=300)
    assert r.returncode == 0, r.stderr
    for name in ("lightmap.exr", "direct.exr", "radiance.exr", "error.exr", "baked.glb",
                 "baked_unlit.glb", "texels.npz", "report.json", "preview.png"):
        assert (out / name).is_file(), name
    report = json.loads((out / "report.json").read_text())
    assert report["passes"]["trace"]["rays"] > 0 and report["passes"]["trace"]["mrays_per_s"] > 0
    assert 0 <= report["error"]["relative_standard_error_mean"] < 1
    assert report["settings"]["directions"] == 16 and report["passes"]["bounces"]["count"] == 1
    # a 64² atlas gathers at every texel (auto: side / 128 < 2)
    trace = report["passes"]["trace"]
    assert trace["gathered_texels"] == report["passes"]["atlas"]["texels"]
    assert trace["lattice_spacing"] == 1 and report["settings"]["indirect_spacing"] == "auto"
    from gi.core.fileio import read_image

    assert np.all(np.isfinite(read_image(out / "lightmap.exr")))
    import OpenImageIO as oiio  # the EXR header says what the pixels are and how they were made

    header = oiio.ImageInput.open(str(out / "lightmap.exr")).spec()
    assert header.getattribute("gi:quantity").startswith("irradiance E")
    assert json.loads(header.getattribute("gi:settings"))["directions"] == 16
    # the .glb variants load back through gi's own glTF reader, lightmap UVs included
    from gi.scene.file import load_scene

    baked = load_scene(out / "baked.glb")
    assert baked.triangle_count == 32 and all(m.uv1 is not None for m in baked.meshes)
    unlit = load_scene(out / "baked_unlit.glb")
    assert unlit.materials[0].albedo_texture is not None
    # sample: the floor under the light is lit, and rows echo the points
    pts = tmp_path / "points.csv"
    pts.write_text("x,y,z\n0.4,0.0,0.18\n0.02,0.0,0.02\n")  # open floor; the front corner
    r = run_gi("sample", str(out), "--points", str(pts), timeout=120)
    assert r.returncode == 0, r.stderr
    header, *lines = r.stdout.strip().splitlines()
    assert header == "x,y,z,E_r,E_g,E_b" and "off every baked surface" not in r.stderr
    rows = [list(map(float, line.split(","))) for line in lines]
    assert len(rows) == 2 and rows[0][:3] == [0.4, 0.0, 0.18]
    assert rows[0][3] > rows[1][3] > 0  # brighter under the lamp than near the open front
    # the viewer renders the bake headless
    shot = tmp_path / "shot.png"
    r = run_view(str(out), "--screenshot", str(shot), "--size", "80,60", timeout=120)
    assert r.returncode == 0, r.stderr
    from PIL import Image

    assert np.asarray(Image.open(shot)).mean() > 5  # not black


def test_bake_bad_input_is_one_line(tmp_path):
    cases = [(["builtin:cornell", "--directions", "0"], "directions"),
             (["builtin:cornell", "--bounces", "many"], "bounces"),
             (["builtin:cornell", "--resolution", "99999"], "resolution"),
             (["builtin:cornell", "--seed", "-1"], "--seed -1"),
             (["builtin:cornell", "--seed", str(2**40)], "--seed"),
             (["builtin:cornell", "--bounces", "1000000"], "--bounces"),
             (["builtin:cornell", "--light-samples", "1000000000"], "light-samples"),
             (["builtin:cornell", "--padding", "1000000"], "--padding"),
             (["builtin:cornell", "--indirect-spacing", "3"], "--indirect-spacing 3"),
             (["builtin:cornell", "--indirect-spacing", "2", "--target-error", "0.1"],
              "--indirect-spacing 2"),
             (["builtin:cornell", "--resolution", "64", "--texel-density", "20"],
              "not both"),
             (["builtin:cornell", "--resolution", "64", "--max-rays", "1000"],
              "would cast"),
             (["builtin:cornell", "--target-error", "0"], "--target-error 0"),
             (["builtin:cornell", "--time-budget", "inf"], "--time-budget inf"),
             (["builtin:cornell", "--shadows", "map", "--shadow-bias", "nan"], "--shadow-bias"),
             (["builtin:cornell", "--cluster", "tcp://127.0.0.1:9", "--connect-timeout", "nan"],
              "--connect-timeout"),
             (["missing.glb"], "no such file")]
    runs = run_gi_all([["bake", *args, "-o", tmp_path / f"o{k}"]
                       for k, (args, _) in enumerate(cases)], timeout=120)
    import re

    for (args, words), r in zip(cases, runs):
        # a pass that ran before the refusal (the atlas, for --max-rays) may say so first
        said = [line for line in r.stderr.splitlines()
                if not re.fullmatch(r"[a-z ]+: \d+/\d+ in [\d.]+ s", line)]
        assert r.returncode == 1 and len(said) == 1 and words in said[0], (args, r.stderr)
