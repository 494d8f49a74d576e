"""The plan: each rule skips work the scene does not need, and skipping changes nothing
(planned bake = --all-effects bake within the Monte Carlo error), counted in rays and passes."""

import numpy as np
import pytest

from gi.bake import BakeSettings, bake
from gi.bake.plan import make_plan, nothing_occludes
from gi.scene.builtin import load_builtin
from gi.scene.model import Environment
from gi.sh.unoccluded import environment_lmax

from gi_cli import run_gi

SETTINGS = BakeSettings(resolution=64, directions=64, bounces=2, light_samples=8)


def both(rt, spec, settings=SETTINGS, edit=None):
    out = []
    for all_effects in (False, True):
        scene = load_builtin(spec)
        if edit:
            edit(scene)
        out.append(bake(rt, scene, settings, plan=make_plan(scene, settings, all_effects)))
    return out


def rays(r):
    return r.rays["direct"] + r.rays["gather"]


def skipped(r):
    return {p.name for p in r.plan.passes if not p.runs}


def test_uniform_unoccluded_environment_is_analytic(rt):
    planned, full = both(rt, "builtin:furnace?albedo=0.7&radiance=1.3")
    assert planned.plan.environment == "analytic" and rays(planned) == 0 < rays(full)
    assert {"gather trace", "bounces", "shadow rays"} <= skipped(planned)
    # all-effects: every gather ray misses and sees L; planned: pi L exactly
    assert np.allclose(planned.irradiance, full.irradiance, rtol=1e-5)


def test_unoccluded_sky_through_sh_matches_sampling(rt):
    planned, full = both(rt, "builtin:plane-sky?light=sky&radiance=2")
    assert planned.plan.environment == "sh" and planned.plan.env_lmax == 1
    assert rays(planned) == 0 < rays(full)
    # SH truncation + quadrature (< 1e-4) against the exact cosine gather of a uniform sky
    assert np.allclose(planned.irradiance, full.irradiance, rtol=1e-4)


def test_no_shadow_rays_when_nothing_can_occlude(rt):
    planned, full = both(rt, "builtin:plane-sky?light=point&intensity=50&height=1.5")
    assert not planned.plan.shadows and planned.rays["direct"] == 0 < full.rays["direct"]
    assert np.array_equal(planned.irradiance, full.irradiance)  # every shadow ray was clear


def test_no_bounces_when_nothing_reflects(rt):
    def black(scene):
        for m in scene.materials:  # the lamp too: it reflects as well as emits
            m.albedo = np.zeros(3)

    planned, full = both(rt, "builtin:cornell", edit=black)
    assert planned.bounces_run == 0 < full.bounces_run
    assert "bounces" in skipped(planned)
    # with albedo 0 every bounce adds exactly nothing
    assert np.array_equal(planned.irradiance, full.irradiance)


def test_no_pass_for_absent_lights_and_probes(rt):
    plan = make_plan(load_builtin("builtin:cornell"), SETTINGS)
    assert {"directional lights", "point and spot lights", "environment", "probes"} <= \
        {p.name for p in plan.passes if not p.runs}
    assert plan.area_lights and plan.shadows and plan.gather
    room = make_plan(load_builtin("builtin:room"), SETTINGS)
    assert room.probes and room.shadows and room.environment == "sampled"


def test_occlusion_is_decided_by_geometry_not_names():
    assert nothing_occludes(load_builtin("builtin:furnace")) is True  # convex
    assert nothing_occludes(load_builtin("builtin:plane-sky")) is True  # a plane
    assert nothing_occludes(load_builtin("builtin:cornell")) is False
    assert nothing_occludes(load_builtin("builtin:sphere-interior")) is False  # sees itself
    scene = load_builtin("builtin:furnace")
    scene.meshes[0].name = "cornell box"  # names change nothing
    assert nothing_occludes(scene) is True


def test_environment_band_limit_from_its_content():
    assert environment_lmax(Environment("constant", color=np.ones(3))) == 0
    sky = Environment("gradient", zenith=np.ones(3), horizon=np.ones(3))
    assert environment_lmax(sky) == 1  # a uniform upper hemisphere is exactly l <= 1
    graded = Environment("gradient", zenith=np.array([0.2, 0.4, 1.0]),
                         horizon=np.ones(3), ground=np.full(3, 0.1))
    lmax = environment_lmax(graded)
    assert lmax >= 2 and environment_lmax(graded, tolerance=1.0) < lmax  # the smallest one


@pytest.mark.parametrize("spec", ["builtin:cornell", "builtin:room", "builtin:sphere-interior",
                                  "builtin:furnace", "builtin:plane-sky",
                                  "builtin:plane-sky?light=sun"])
def test_every_builtin_gets_a_plan_with_reasons(spec):
    plan = make_plan(load_builtin(spec), SETTINGS)
    assert plan.passes and all(p.why for p in plan.passes)
    assert len({p.name for p in plan.passes}) == len(plan.passes)


def test_plan_command(tmp_path):

    r = run_gi("plan", "builtin:furnace", "--resolution", "64", timeout=300)
    assert r.returncode == 0, r.stderr
    assert "skip gather trace" in r.stdout and "E = pi L" in r.stdout
    assert "estimate:" in r.stdout and "0 rays" in r.stdout
