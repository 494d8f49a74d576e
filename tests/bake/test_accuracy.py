"""The bake's error follows its knobs: emitters by multiple importance sampling, stratified
light samples that follow the directions, and error estimates calibrated to the truth
(gi.bake.mis, gi.bake.calibrate)."""

from dataclasses import replace

import numpy as np
import pytest

from gi.bake import BakeSettings, bake
from gi.bake.calibrate import estimated_error
from gi.bake.plan import make_plan
from gi.bake.passes import LIGHT_SHARE
from gi.core.color import LUMINANCE
from gi.output.sweep import analytic_reference, errors
from gi.scene.builtin import _box_quads, _flat_mesh, load_builtin
from gi.scene.model import Material, Scene


def glowing_box(emission: float = 1.0, albedo: float = 0.5) -> Scene:
    """A closed box whose six inner faces all emit Le and reflect rho: every texel sees
    E = pi Le / (1 - rho) (the integrating sphere's argument holds for any closed shape)."""
    lo, hi = np.array([-1.0, 0.0, -0.7]), np.array([1.0, 1.2, 0.7])  # not a cube: corners vary
    wall = Material("wall", np.full(3, albedo), np.full(3, emission))
    return Scene("glowing-box", [_flat_mesh("box", _box_quads(lo, hi), 0,
                                            facing=(lo + hi) / 2)], [wall])


def test_a_glowing_closed_box_is_within_one_percent_at_every_texel(rt):
    # light sampling alone (by area, 1/d^2 near every edge and corner) left single texels 35%
    # off; the gather's cosine samples see a constant there, and MIS lets them count
    r = bake(rt, glowing_box(), BakeSettings(resolution=48))
    exact = np.pi * 1.0 / (1 - 0.5)
    rel = np.abs(r.irradiance @ LUMINANCE - exact) / exact
    assert r.job.mis is not None and r.job.light_samples == r.settings.directions // LIGHT_SHARE
    assert rel.max() <= 0.01, f"worst texel {rel.max():.4f}"


def test_mis_weights_sum_to_one(rt):
    # the same direct light three ways: both strategies weighted (MIS), the gather alone
    # (light_samples = 0: every weight 1 on the gather's side) and the light samples with many
    # more samples; weights that did not sum to one would show as a bias between them
    scene = load_builtin("builtin:cornell")
    base = BakeSettings(resolution=48, directions=256, bounces=0)
    mis = bake(rt, scene, base)
    gather_only = bake(rt, scene, replace(base, light_samples=0, seed=2))
    strong = bake(rt, scene, replace(base, directions=2048, seed=3))
    assert mis.job.mis is not None and gather_only.job.light_samples == 0
    for other in (gather_only, strong):
        a, b = mis.irradiance @ LUMINANCE, other.irradiance @ LUMINANCE
        # the difference of two independent means over all texels, against its standard error
        se = np.sqrt(np.sum(mis.std_error ** 2) + np.sum(other.std_error ** 2)) / len(a)
        assert abs(a.mean() - b.mean()) <= 4 * se, (a.mean(), b.mean(), se)


def test_light_samples_follow_the_directions(rt):
    scene = load_builtin("builtin:cornell")
    for d in (16, 64):
        r = bake(rt, scene, BakeSettings(resolution=32, directions=d))
        assert r.job.light_samples == d // LIGHT_SHARE
    r = bake(rt, scene, BakeSettings(resolution=32, directions=64, light_samples=8))
    assert r.job.light_samples == 8  # the override
    sky = load_builtin("builtin:plane-sky?light=sun")
    assert bake(rt, sky, BakeSettings(resolution=32, directions=64)).job.light_samples == 0


@pytest.fixture(scope="module")
def cornell_reference(rt):
    """A converged Cornell box (4096 directions and light samples, bounces to 1e-5)."""
    s = BakeSettings(resolution=48, directions=4096, light_samples=4096, seed=1001,
                     tolerance=1e-5)
    return bake(rt, load_builtin("builtin:cornell"), s)


def test_error_falls_at_least_as_fast_as_one_over_root_n(rt, cornell_reference):
    ref = cornell_reference.irradiance @ LUMINANCE
    rel = []
    for d in (16, 64, 256):
        r = bake(rt, load_builtin("builtin:cornell"), BakeSettings(resolution=48, directions=d))
        rel.append(errors(r.irradiance, ref, r.std_error, cornell_reference.std_error)["rel_mean"])
    # 4x the directions (and light samples): Monte Carlo's 1/sqrt(N) halves the error; the
    # stratified samples must do at least that
    assert rel[1] <= 0.5 * rel[0] and rel[2] <= 0.5 * rel[1], rel


@pytest.mark.parametrize("d", [16, 64, 256])
def test_error_estimates_cover_the_truth(rt, cornell_reference, d):
    r = bake(rt, load_builtin("builtin:cornell"), BakeSettings(resolution=48, directions=d))
    e = errors(r.irradiance, cornell_reference.irradiance @ LUMINANCE, r.std_error,
               cornell_reference.std_error, r.calibration.z95)
    assert e["inside_95"] >= 0.9, e
    # the calibrated estimate of the mean error is the true one to within 1.5x either way
    assert 1 / 1.5 <= e["est_rel_mean"] / e["rel_mean"] <= 1.5, e
    assert r.calibration.texels >= 128 and 0 < r.calibration.gather < 1


def test_integrating_sphere_estimates_against_the_closed_form(rt):
    spec = "builtin:sphere-interior?albedo=0.5&subdivisions=2"
    s = BakeSettings(resolution=48, directions=64, estimator="uniform")
    scene = load_builtin(spec)
    r = bake(rt, scene, s, plan=make_plan(scene, s, all_effects=True))
    exact = analytic_reference(spec)(r.samples.position.astype(float))
    e = errors(r.irradiance, exact, r.std_error, 0.0, r.calibration.z95)
    assert e["inside_95"] >= 0.9, e
    assert 1 / 1.5 <= e["est_rel_mean"] / e["rel_mean"] <= 1.5, e
    # and the 95% relative errors the adaptive bakes judge texels by are made of the same
    err = estimated_error(r.irradiance, r.std_error, r.calibration.z95)
    assert np.all(np.isfinite(err)) and err.mean() > 0


@pytest.mark.parametrize("estimator", ["cosine", "uniform"])
def test_smooth_normals_on_facets_give_no_bias(rt, estimator):
    """The integrating sphere at 320 facets, its interpolated normals 10 degrees off each
    facet: the direct light must be pi Le at every texel. Light samples weighted by the plain
    cosine with the shading normal missed the sliver of its hemisphere below the facet's
    plane, which the gather folds back above it: -1.5e-3 on the mean, against a mean's
    standard error of ~2e-5 (the texels' own estimates, independent between texels)."""
    spec = "builtin:sphere-interior?albedo=0.8&subdivisions=2"
    scene = load_builtin(spec)
    r = bake(rt, scene, BakeSettings(resolution=64, directions=512, bounces=0,
                                     estimator=estimator))
    exact = np.pi * scene.materials[0].emission @ LUMINANCE
    rel = r.irradiance @ LUMINANCE / exact - 1
    se_mean = np.sqrt(np.sum((r.std_error / exact) ** 2)) / len(rel)
    assert abs(rel.mean()) <= 4 * se_mean, (rel.mean(), se_mean)
