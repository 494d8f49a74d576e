"""What a bake by a plan will cost: its rays, device memory and time, from its atlas and a
short calibration trace on this device. The counts are the bake's own rules
(gi.bake.passes), so the estimate and the bake cannot disagree on what is cast."""

from __future__ import annotations

import time

import numpy as np

from gi.atlas.raster import Atlas, atlas_memory, build_atlases
from gi.bake.direct import direct_rays, emitters, pack_lights
from gi.bake.leak_guard import survey_rays
from gi.bake.mis import weighs_emitters
from gi.bake.lit import lit_samples_per_texel
from gi.bake.passes import gather_rays, light_samples_per_texel, lit_rays
from gi.bake.pipeline import Geometry, gather_spacing, geometry_stage
from gi.bake.surveys import survey_stage, surveys
from gi.bake.plan import Plan
from gi.bake.record import record_bytes
from gi.bake.settings import BakeSettings
from gi.bake.sparse import atlas_interpolation
from gi.core.runtime import Runtime
from gi.scene.model import Scene
from gi.trace.bvh import trace
from gi.trace.shadow_map import mapped_kinds

CALIBRATION_RAYS = 20000


def gathered_texels(rt: Runtime, atlas: Atlas, geo: Geometry, settings: BakeSettings,
                    plan: Plan) -> int:
    """How many texels the gather runs at: every one, or the sparse gather's points
    (gi.bake.sparse), found by the bake's own stages (its survey, then Ward's rule)."""
    spacing = gather_spacing(plan, atlas)
    if spacing == 1:
        return atlas.texel_count
    _, harmonic, _ = survey_stage(rt, geo, settings.seed, plan.leak_guard)
    return len(atlas_interpolation(atlas, geo.samples, harmonic, spacing).points)


def estimate(rt: Runtime, scene: Scene, settings: BakeSettings, plan: Plan) -> dict:
    """Expected rays, memory and time of a bake by `plan` (random rays from the texels
    measure this device's rate; the hemisphere survey counted at all its rays, an upper
    bound: its second half runs only where the first saw a back face)."""
    atlas = build_atlases(rt, scene, settings.uv_settings())[0]
    texels = atlas.texel_count
    geo = geometry_stage(rt, scene, atlas)
    tris, tri_mat, bvh = geo.tri_pos, geo.tri_mat, geo.bvh
    emitter_count = len(emitters(scene, tris, tri_mat).rows)
    light_samples = light_samples_per_texel(settings.light_samples, settings.directions,
                                            emitter_count, plan.area_lights)
    mapped = len(mapped_kinds(pack_lights(scene))) \
        if settings.shadows == "map" and plan.shadows else 0
    peel = settings.visibility == "peel"
    gathered = gathered_texels(rt, atlas, geo, settings, plan)
    direct = direct_rays(texels, len(scene.lights), mapped, light_samples, plan.shadows,
                         settings.shadow_samples) + \
        survey_rays(texels, surveys(plan, gather_spacing(plan, atlas)))
    lit = lit_samples_per_texel(settings, plan, len(scene.lights),
                                not scene.environment.is_black)
    gather = gather_rays(gathered, settings.directions, plan.gather and not peel) + \
        lit_rays(gathered, lit)
    mis = weighs_emitters(plan.gather, plan.area_lights, settings.visibility, emitter_count)
    memory = atlas_memory(atlas.layout.width, atlas.layout.height) + (
        record_bytes(gathered, settings.directions, mis or lit > 0) + 8 * gathered * lit
        if plan.gather else 0) + (
        4 * settings.peel_resolution ** 2 * (settings.peel_layers + 1) if peel else 0)
    rng = np.random.default_rng(0)
    pick = rng.integers(0, max(texels, 1), CALIBRATION_RAYS)
    org = atlas.position[atlas.mask][pick] + 1e-4 * scene.size * atlas.normal[atlas.mask][pick]
    dirs = rng.normal(size=(len(pick), 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    trace(rt, bvh, org[:256], dirs[:256])  # kernels built
    t = time.perf_counter()
    trace(rt, bvh, org, dirs)
    rate = len(pick) / max(time.perf_counter() - t, 1e-9)
    return {"texels": int(texels), "gathered": int(gathered), "rays": int(direct + gather),
            "memory_mib": round(memory / 2**20, 1), "rays_per_s": round(rate), "seconds": round(
                (direct + gather) / rate, 2),
            # passes that cast no rays are not in "seconds"
            "not_timed": [name for name, on in (("shadow maps", bool(mapped)),
                                                ("depth separation", peel and plan.gather))
                          if on]}
