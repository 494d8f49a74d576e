"""The bake's surveys of what each texel sees, from the stage cache where their inputs are
unchanged: the hemisphere survey (gi.bake.leak_guard: points inside geometry, Ward's
distances) and the sky's openings (gi.bake.openings). Both depend on the geometry, the
cut-outs and the seed, the openings on the sky as well, not on the lights: a bake whose
lights changed, or the same scene baked into another folder (gi.bake.cache.shared_cache),
casts none of their rays again.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gi.bake.cache import StageCache
from gi.bake.leak_guard import BACKFACE_LIMIT, hemisphere_survey
from gi.bake.openings import Openings, sky_openings, survey_rays
from gi.bake.plan import Plan
from gi.core.runtime import Runtime
from gi.scene.model import Environment

if TYPE_CHECKING:  # gi.bake.pipeline imports this
    from gi.bake.pipeline import Geometry


def surveys(plan: Plan, spacing: int) -> bool:
    """Whether the bake surveys the hemispheres: for the leak guard, or for the distances
    the sparse gather's lattice is refined by."""
    return plan.leak_guard or spacing > 1


def survey_stage(rt: Runtime, geo: Geometry, seed: int, leak_guard: bool,
                 cache: StageCache | None = None, key: str = ""
                 ) -> tuple[np.ndarray | None, np.ndarray, int]:
    """(T,) bool: texels whose sample point is inside geometry (gi.bake.leak_guard; None
    without the guard), (T,) each texel's harmonic mean distance (gi.bake.sparse), rays cast:
    none where the stage cache holds the survey under `key` (gi.bake.cache.survey_key)."""
    hit = cache.get("survey", key) if cache else None
    back, harmonic, rays = (hit["back"], hit["harmonic"], 0) if hit is not None else \
        hemisphere_survey(rt, geo.bvh, geo.samples, geo.eps, seed=seed)
    if cache and hit is None:
        cache.put("survey", key, dict(back=back, harmonic=harmonic))
    return (back > BACKFACE_LIMIT if leak_guard else None), harmonic, rays


def openings_stage(rt: Runtime, geo: Geometry, environment: Environment, seed: int,
                   rejected: np.ndarray | None, cache: StageCache | None = None,
                   key: str = "") -> tuple[Openings | None, int, bool]:
    """The sky's openings (gi.bake.openings.sky_openings), the rays cast for them, and whether
    they came from the stage cache (under `key`, gi.bake.cache.openings_key: none cast); none
    under a black sky."""
    if environment.is_black:
        return None, 0, False
    hit = cache.get("openings", key) if cache else None
    if hit is not None:
        found = Openings(hit["lo"], hit["hi"], hit["cell"], hit["power"], hit["area"],
                         float(hit["box_area"][0])) if len(hit["lo"]) else None
        return found, 0, True
    found = sky_openings(rt, geo.bvh, geo.samples, geo.tri_pos, environment, geo.eps, seed,
                         rejected)
    if cache:
        empty = np.zeros(0)
        cache.put("openings", key, dict(
            lo=found.lo, hi=found.hi, cell=found.cell, power=found.power, area=found.area,
            box_area=np.array([found.box_area])) if found is not None else dict(
            lo=empty, hi=empty, cell=empty, power=empty, area=empty, box_area=empty))
    return found, survey_rays(len(geo.samples.texel), rejected, environment), False
