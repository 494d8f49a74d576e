"""--target-error and --time-budget (gi.bake.adaptive): refinement by the error estimate."""

import time

import numpy as np
import pytest

from gi.bake import BakeSettings, bake
from gi.bake.adaptive import bake_in_budget, bake_to_target, merge
from gi.bake.calibrate import estimated_error
from gi.bake.plan import make_plan
from gi.core.color import LUMINANCE
from gi.core.errors import GiError
from gi.output.sweep import analytic_reference
from gi.scene.builtin import load_builtin

# the eq. 11 (uniform) estimator has real per-texel noise under these closed-form scenes
CASES = [("builtin:sphere-interior?albedo=0.5&subdivisions=2", dict(light_samples=4)),
         ("builtin:plane-sky?zenith=2&horizon=0.5", dict())]


def _settings(**kw):
    return BakeSettings(resolution=32, directions=16, estimator="uniform", **kw)


def test_merge_pools_two_estimates_into_one():
    rng = np.random.default_rng(3)
    a, b = rng.normal(2.0, 1.5, (5, 16)), rng.normal(2.0, 1.5, (5, 48))
    mean, var, count = a.mean(1), np.full(5, 1.5 ** 2 / 16), np.full(5, 16)
    index = np.arange(5)
    merge(mean, var, count, index, b.mean(1), np.full(5, 1.5 ** 2 / 48), 48)
    assert np.allclose(mean, np.concatenate([a, b], 1).mean(1), rtol=1e-12)
    assert np.allclose(var, 1.5 ** 2 / 64, rtol=1e-12)  # the variance of a 64-sample mean
    assert np.all(count == 64)


@pytest.mark.parametrize("spec,kw", CASES)
def test_target_error_is_met_against_the_closed_form(rt, spec, kw):
    target = 0.05
    scene = load_builtin(spec)
    s = _settings(**kw)
    plan = make_plan(scene, s, all_effects=True)  # sampled, so there is noise to refine
    first = bake(rt, scene, s, plan=plan)
    assert np.percentile(estimated_error(first.irradiance, first.std_error), 50) > target
    r = bake_to_target(rt, load_builtin(spec), s, target, plan)
    info = r.adaptive
    assert info["met"] and info["rounds"] >= 1 and info["directions"]["max"] > 16
    assert info["estimated_error_95"]["max"] <= target
    exact = analytic_reference(spec)(r.samples.position.astype(float))
    rel = np.abs(r.irradiance @ LUMINANCE - exact) / exact
    # every texel's 95% interval is within the target, so at least 95% of texels should be
    # within it too; 90% leaves room for the binomial spread of ~300 texels
    assert np.mean(rel <= target) >= 0.9


def test_refinement_stays_unbiased_and_calibrated(rt):
    spec, kw = CASES[1]
    s = _settings(**kw)
    scene = load_builtin(spec)
    r = bake_to_target(rt, scene, s, 0.2, make_plan(scene, s, all_effects=True))
    exact = analytic_reference(spec)(r.samples.position.astype(float))
    diff = r.irradiance @ LUMINANCE - exact
    assert np.mean(np.abs(diff) <= 1.96 * r.std_error) >= 0.9
    assert abs(diff.mean()) <= 4 * np.sqrt(np.mean(r.std_error ** 2) / len(diff))


def test_time_budget_refines_the_worst_texels(rt):
    """Judged by the truth (the integrating sphere's closed form), not by the estimates: the
    rounds lower the texels' real error, and most where the first bake was worst."""
    spec, kw = CASES[0]
    s = _settings(**kw)
    scene = load_builtin(spec)
    plan = make_plan(scene, s, all_effects=True)
    t = time.perf_counter()
    first = bake(rt, scene, s, plan=plan)
    budget = 2 * (time.perf_counter() - t) + 1.0  # room for rounds after the first bake
    r = bake_in_budget(rt, load_builtin(spec), s, budget, plan)
    assert r.adaptive["rounds"] >= 1
    exact = analytic_reference(spec)(r.samples.position.astype(float))
    before = np.abs(first.irradiance @ LUMINANCE - exact) / exact
    after = np.abs(r.irradiance @ LUMINANCE - exact) / exact
    assert after.mean() < before.mean()
    # the worst quarter by the truth: a texel refined once is the mean of its first estimate
    # and as many new samples, (e1 + e2) / 2 with e2 independent of the e1 that put it here,
    # about half its error; 0.8 leaves room for texels the estimate did not pick
    worst = before >= np.percentile(before, 75)
    assert after[worst].mean() < 0.8 * before[worst].mean()


def test_bad_goals_are_one_line_errors(rt):
    scene = load_builtin(CASES[1][0])
    with pytest.raises(GiError, match="target_error"):
        bake_to_target(rt, scene, _settings(), 0.0)
    with pytest.raises(GiError, match="time_budget"):
        bake_in_budget(rt, scene, _settings(), -1.0)
