"""SH probes captured from a baked scene (paper §5.2.2-5.2.4)."""

import json
from math import pi

import numpy as np
import pytest

from gi.bake import BakeSettings, bake
from gi.bake.cache import scene_key
from gi.core.errors import GiError
from gi.envmap.layout import Layout, directions, solid_angles
from gi.output.folder import BakeFolder
from gi.output.write import report, write_bake_outputs
from gi.probes.capture import Capturer
from gi.probes.bake import bake_probes, probe_keys, update_probes
from gi.probes.grid import ProbeGrid, ProbeSet
from gi.scene.builtin import load_builtin
from gi.scene.glb import split_glb
from gi.sh.basis import basis_f64
from gi.sh.irradiance import irradiance_f64
from gi.sh.window import fibonacci_sphere

from references import raycast_radiance


def _baked(rt, spec, **kw):
    settings = dict(resolution=96, directions=64, bounces="auto")
    settings.update(kw)
    return bake(rt, load_builtin(spec), BakeSettings(**settings))


def _capturer(rt, result, size=128, lmax=2):
    return Capturer(rt, result.bvh, result.atlas.layout.uv, result.two_sided,
                    result.image(result.radiance, dilated=True), result.scene.environment, size,
                    lmax)


def test_furnace_probe_sees_pi_l(rt):
    # albedo 1: the sphere sends out exactly the sky's L, so the probe sees L everywhere
    r = _baked(rt, "builtin:furnace?albedo=1.0&radiance=2", bounces=1)
    cap = _capturer(rt, r).capture([[0.0, 0.0, 3.0]])
    e = irradiance_f64(cap.coeffs[0], 2, fibonacci_sphere(500))
    # the bake's E = pi L to 1e-5, the projection to 1e-5 relative
    assert np.abs(e / (2 * pi) - 1).max() < 1e-4
    assert cap.backface_fraction[0] == 0


def test_integrating_sphere_probe(rt):
    rho = 0.5
    r = _baked(rt, f"builtin:sphere-interior?albedo={rho}&emission=1&subdivisions=2")
    cap = _capturer(rt, r).capture([[0.0, 0.0, 0.0]])
    e = irradiance_f64(cap.coeffs[0], 2, fibonacci_sphere(500))
    assert np.abs(e / (pi / (1 - rho)) - 1).max() < 0.02  # as the bake's own bound


@pytest.fixture(scope="module")
def cornell(rt):
    return _baked(rt, "builtin:cornell", resolution=128, directions=128, bounces=3)


def test_cornell_probe_sees_red_and_green(rt, cornell):
    cap = _capturer(rt, cornell).capture([[0.278, 0.27, 0.28]])
    l11 = cap.coeffs[0][3]  # Y_11 = 0.488603 x: the red wall is at +x, the green one at -x
    assert l11[0] > 0 > l11[1]
    assert l11[0] - l11[1] > 0.05 * cap.coeffs[0][0].mean()


def test_probe_matches_a_float64_ray_cast_of_the_same_scene(rt, cornell):
    """The capture (capture.cl's float32 rays through the BVH, then the SH projection kernel)
    against a float64 brute-force ray cast of the baked scene (tests/references.py)."""
    p = [0.3, 0.3, 0.25]
    size = 128
    cap = _capturer(rt, cornell, size)
    got = cap.capture([p]).coeffs[0]
    texels = cap.texel_radiance().astype(float)
    radiance = cornell.image(cornell.radiance, dilated=True)
    args = (cornell.tri_pos, cornell.atlas.layout.uv, cornell.two_sided, radiance, p)
    layout = Layout("paraboloid", size)
    ref, margin = raycast_radiance(*args, directions(layout))
    # 1. Each texel's radiance is the reference's, except where the lookup is a tie that
    # float32 may break the other way: a hit within 1e-4 (barycentric) of an edge, or
    # lightmap coordinates within 1e-3 texels of a texel border (float32's relative 6e-8 of
    # coordinates up to 128 texels is 8e-6 texels; 100x that)
    same = np.all(np.abs(texels - ref) <= 1e-5 * np.maximum(np.abs(ref), 1e-3), axis=1)
    assert np.all(same | (margin < 1e-3)), f"{np.count_nonzero(~same & (margin >= 1e-3))} texels"
    # 2. The coefficients against the float64 projection of a finer ray cast (512^2). Both
    # point-sample texels: exact where radiance is smooth (an O(h^2) midpoint error, below
    # 1e-3 of the largest coefficient here) and off by up to a texel's jump where an edge
    # crosses it. A texel is an edge texel where it differs from a neighbour by over 5% of
    # the maximum; it and a neighbour may each be off by that jump L |Y| dw.
    fine = Layout("paraboloid", 4 * size)
    ref_fine, _ = raycast_radiance(*args, directions(fine))
    want = (basis_f64(directions(fine), 2) * solid_angles(fine)[:, None]).T @ ref_fine

    def edge_bound(values: np.ndarray, lay: Layout) -> np.ndarray:
        img = values.reshape(2, lay.n, lay.n, 3)
        jump = np.zeros((2, lay.n, lay.n))
        for axis in (1, 2):
            d = np.abs(np.diff(img, axis=axis)).max(axis=-1)
            for pad in ((0, 1), (1, 0)):
                widths = [(0, 0)] * 3
                widths[axis] = pad
                jump = np.maximum(jump, np.pad(d, widths))
        edge = (jump > 0.05 * img.max()).ravel()
        y = np.abs(basis_f64(directions(lay), 2))
        return 2 * (y[edge] * (jump.ravel()[edge] * solid_angles(lay)[edge])[:, None]).sum(0)

    bound = edge_bound(texels, layout) + edge_bound(ref_fine, fine)
    smooth = 1e-3 * np.abs(want).max()
    assert np.all(np.abs(got - want) <= bound[:, None] + smooth)


def test_probe_inside_geometry_is_flagged_and_skipped(rt, cornell):
    cap = _capturer(rt, cornell)
    inside_tall_block = [0.37, 0.15, 0.35]
    open_air = [0.278, 0.27, 0.1]
    keys = probe_keys("k", np.array([inside_tall_block, open_air]), 128, 2)
    probes = update_probes(cap, np.array([inside_tall_block, open_air]), keys, {})
    assert probes.inside.tolist() == [True, False]
    # interpolation never uses the probe inside geometry
    assert np.allclose(probes.irradiance_coeffs_at(inside_tall_block), probes.coeffs[1])


def test_trilinear_interpolation_of_a_grid():
    grid = ProbeGrid(np.zeros(3), np.ones(3), (3, 3, 3))
    pos = grid.positions()
    coeffs = np.zeros((27, 9, 3))
    coeffs[:, 0, 0] = pos @ [1.0, 2.0, 3.0] + 0.5  # linear: trilinear is exact
    probes = ProbeSet(pos, coeffs, np.zeros(27, bool), [str(i) for i in range(27)], 2, grid)
    for p in ([0.3, 1.7, 0.9], [2.0, 0.0, 1.5], [1.0, 1.0, 1.0]):
        assert probes.irradiance_coeffs_at(p)[0, 0] == pytest.approx(np.dot(p, [1, 2, 3]) + 0.5)
    # a corner inside geometry is left out and the rest renormalised
    probes.inside[grid.flat(1, 1, 1)] = True
    got = probes.irradiance_coeffs_at([0.9, 0.9, 0.9])[0, 0]
    corners = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1)]
    w = np.array([np.prod([0.9 if c else 0.1 for c in corner]) for corner in corners])
    vals = np.array([np.dot(c, [1, 2, 3]) + 0.5 for c in corners])
    assert got == pytest.approx((w * vals).sum() / w.sum())


def test_only_what_changed_is_recaptured(rt, tmp_path):
    scene = load_builtin("builtin:room")
    settings = BakeSettings(resolution=64, directions=16, bounces=1)
    base = scene_key(scene, settings)
    # moving the dynamic vase changes no key
    for m in scene.dynamic_meshes:
        m.positions = m.positions + [0.5, 0.0, 0.3]
    assert scene_key(scene, settings) == base
    # a light or the sky changes every key
    scene.lights[0].intensity *= 2
    assert scene_key(scene, settings) != base
    scene.lights[0].intensity /= 2
    scene.environment.zenith = scene.environment.zenith * 1.1
    assert scene_key(scene, settings) != base
    # through the bake: a second bake of the same scene reuses every probe
    r = bake(rt, load_builtin("builtin:room"), settings)
    folder = BakeFolder(tmp_path)
    first = bake_probes(rt, r, folder.earlier_probes(), size=32)
    folder.write_probes(first)
    assert len(first.recomputed) == len(first.keys) > 0
    again = bake_probes(rt, r, folder.earlier_probes(), size=32)
    assert again.recomputed == [] and np.array_equal(again.coeffs, first.coeffs)
    data = json.loads((tmp_path / "probes.json").read_text())
    assert data["grid"]["shape"] == list(first.grid.shape) and data["lmax"] == 2
    three = json.loads((tmp_path / "probes_threejs.json").read_text())
    assert three[0]["type"] == "LightProbe" and len(three[0]["sh"]) == 27


def test_probes_captured_beside_the_outputs_are_the_same_and_counted_once(rt, tmp_path):
    """The outputs' writer captures the probes on a thread of its own while it writes the
    images: the probes are those of a capture on the caller's thread, bit for bit; baked.glb
    names them; report.json's total counts their time once, inside the outputs' pass; a
    capture that fails writes nothing."""
    r = bake(rt, load_builtin("builtin:room"), BakeSettings(resolution=64, directions=16,
                                                            bounces=1))
    alone = bake_probes(rt, r, size=32)
    write_bake_outputs(rt, r, tmp_path / "a", preview=False,
                       probes=lambda: bake_probes(rt, r, size=32))
    folder = BakeFolder(tmp_path / "a")
    beside = folder.probes()
    assert beside.keys == alone.keys
    assert np.array_equal(beside.coeffs.astype(np.float32), alone.coeffs.astype(np.float32))
    gltf, _ = split_glb((tmp_path / "a" / "baked.glb").read_bytes())
    assert gltf["extras"]["gi"]["probes"] == "probes.json"
    assert "probes" in folder.report()["passes"]
    # the total counts the probes once: inside the outputs' pass where that is there (made-up
    # durations, so that the sums are exact)
    def total(extra: dict) -> float:  # report.json's total over these passes
        return report(r, rt, extra)["seconds"]

    assert total({"load": 0.5, "probes": 2.0, "outputs": 3.0}) == \
        total({"load": 0.5, "outputs": 3.0})
    assert total({"load": 0.5, "probes": 2.0}) == pytest.approx(total({"load": 0.5}) + 2.0,
                                                                abs=1e-3)

    def broken():
        raise GiError("no device left")

    with pytest.raises(GiError, match="no device left"):
        write_bake_outputs(rt, r, tmp_path / "b", preview=False, probes=broken)
    assert not (tmp_path / "b").exists()
