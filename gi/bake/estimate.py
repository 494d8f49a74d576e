"""What a bake by a plan will cost: its rays, device memory and time, from its atlas and a
short calibration trace on this device. The counts are the bake's own rules
(gi.bake.passes), so the estimate and the bake cannot disagree on what is cast."""

from __future__ import annotations

import time

import numpy as np

from gi.atlas.raster import atlas_memory, build_atlases, triangle_arrays
from gi.bake.direct import emitters
from gi.bake.leak_guard import PROBE_RAYS
from gi.bake.passes import direct_rays, gather_rays, light_samples_per_texel
from gi.bake.plan import Plan
from gi.bake.record import record_bytes
from gi.bake.settings import BakeSettings
from gi.core.runtime import Runtime
from gi.scene.model import Scene
from gi.trace.bvh import build_bvh, trace

CALIBRATION_RAYS = 20000


def estimate(rt: Runtime, scene: Scene, settings: BakeSettings, plan: Plan) -> dict:
    """Expected rays, memory and time of a bake by `plan` (random rays from the texels
    measure this device's rate)."""
    atlas = build_atlases(rt, scene, settings.uv_settings())[0]
    texels = atlas.texel_count
    tris, _, tri_mat = triangle_arrays(scene, atlas.layout)
    light_samples = light_samples_per_texel(settings.light_samples, settings.directions,
                                            len(emitters(scene, tris, tri_mat).rows),
                                            plan.area_lights)
    mapped = sum(light.kind == "directional" for light in scene.lights) \
        if settings.shadows == "map" and plan.shadows else 0
    direct = direct_rays(texels, len(scene.lights), mapped, light_samples, plan.shadows)
    direct += texels * PROBE_RAYS if plan.leak_guard else 0
    peel = settings.visibility == "peel"
    gather = gather_rays(texels, settings.directions, plan.gather and not peel)
    memory = atlas_memory(atlas.layout.width, atlas.layout.height) + (
        record_bytes(texels, settings.directions) if plan.gather else 0) + (
        4 * settings.peel_resolution ** 2 * (settings.peel_layers + 1) if peel else 0)
    bvh = build_bvh(rt, tris)
    rng = np.random.default_rng(0)
    pick = rng.integers(0, max(texels, 1), CALIBRATION_RAYS)
    org = atlas.position[atlas.mask][pick] + 1e-4 * scene.size * atlas.normal[atlas.mask][pick]
    dirs = rng.normal(size=(len(pick), 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    trace(rt, bvh, org[:256], dirs[:256])  # kernels built
    t = time.perf_counter()
    trace(rt, bvh, org, dirs)
    rate = len(pick) / max(time.perf_counter() - t, 1e-9)
    return {"texels": int(texels), "rays": int(direct + gather), "memory_mib":
            round(memory / 2**20, 1), "rays_per_s": round(rate), "seconds": round(
                (direct + gather) / rate, 2),
            # passes that cast no rays are not in "seconds"
            "not_timed": [name for name, on in (("shadow maps", bool(mapped)),
                                                ("depth separation", peel and plan.gather))
                          if on]}
