"""The rays a bake will cast, counted by the passes' rules (gi.bake.passes), and the refusal
of absurd work before the traced passes run."""

from __future__ import annotations

from gi.bake.direct import direct_rays
from gi.bake.passes import BakeJob, gather_rays, lit_rays
from gi.bake.plan import Plan
from gi.bake.settings import BakeSettings
from gi.core.errors import SettingError
from gi.trace.shadow_map import mapped_lights


def work_rays(job: BakeJob, settings: BakeSettings, plan: Plan, gathered: int | None = None,
              survey: int = 0) -> int:
    """The rays of a bake of `job` by gi.bake.passes' counting rules: the direct pass's, the
    gather's at `gathered` texels (default all), and `survey`, the hemisphere survey's."""
    texels = len(job.position)
    return direct_rays(texels, len(job.lights), mapped_lights(job.shadow_maps),
                       job.light_samples, job.shadows, job.shadow_samples) + survey + \
        gather_rays(texels if gathered is None else gathered, job.directions,
                    plan.gather and settings.visibility == "rays") + \
        lit_rays(texels if gathered is None else gathered, job.lit_samples)


def check_work(job: BakeJob, settings: BakeSettings, plan: Plan, gathered: int | None = None,
               survey: int = 0) -> None:
    """Refuse absurd work before the traced passes run (direct light, the gather and its
    bounces: all but the survey's rays, whose count is linear in the texels): the bake's
    `work_rays` against BakeSettings.max_rays. The atlas, the BVH, the survey and the shadow
    maps have run by then: they decide how many texels gather."""
    rays = work_rays(job, settings, plan, gathered, survey)
    if rays > settings.max_rays:
        raise SettingError("BakeSettings.max_rays", settings.max_rays,
                           f"this bake would cast {rays:.3g} rays ({len(job.position)} texels "
                           f"x {job.directions} directions and {job.light_samples} light "
                           "samples): lower the directions or the resolution, or raise the "
                           "limit")
