"""E of the lights, the bake's `lights_stage`: the direct pass (gi.bake.direct, behind the
Passes interface) plus an environment nothing occludes, which needs no rays (the plan's
analytic and SH rules)."""

from __future__ import annotations

import numpy as np

from gi.bake.passes import Direct, Passes
from gi.bake.plan import Plan
from gi.scene.model import Scene
from gi.sh.unoccluded import environment_irradiance


def unoccluded_environment(scene: Scene, plan: Plan, normals: np.ndarray) -> np.ndarray | float:
    """E from an environment nothing occludes, without rays (the plan's analytic/sh rules);
    0 when the gather samples the environment instead."""
    env = scene.environment
    if plan.environment == "analytic":  # uniform, unoccluded: E = pi L
        return np.pi * np.asarray(env.color, np.float32) * env.intensity
    if plan.environment == "sh":
        return environment_irradiance(env, plan.env_lmax, normals).astype(np.float32)
    return 0.0


def lights_stage(passes: Passes, scene: Scene, plan: Plan, normals: np.ndarray) -> Direct:
    """(E of the lights and of an unoccluded environment, its variance, the lights'
    irradiance vector for a directional bake, whose plan samples the environment instead, and
    the shadow rays cast)."""
    e, var, vector, rays = passes.direct()
    return e + unoccluded_environment(scene, plan, normals), var, vector, rays
