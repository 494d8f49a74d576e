"""Direct light per texel (paper §6.2 by shadow rays or shadow maps; kernels/direct.cl).

Punctual lights come from the scene (`KHR_lights_punctual`, the scene file's sun); area lights
are the static emissive triangles, picked in proportion to their power (Le luminance x area,
twice for double-sided) and sampled uniformly on their area.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from gi.core.color import LUMINANCE
from gi.core.runtime import (Runtime, device_buffer, get_program, launch_ranges, spread,
                             to_device)
from gi.scene.model import Scene, triangle_areas
from gi.trace.shadow_map import shadow_map_args

LIGHT_KIND = {"directional": 0, "point": 1, "spot": 2}
SHADOW_PROBES = 5  # kernels/direct.cl: the rays that decide whether a texel casts more


def pack_lights(scene: Scene) -> np.ndarray:
    """(L, 16) float32 rows for kernels/direct.cl."""
    rows = []
    for light in scene.lights:
        row = np.zeros(16, np.float32)
        row[0] = LIGHT_KIND[light.kind]
        row[1:4] = np.asarray(light.color, float) * light.intensity
        row[4:7] = light.position
        row[7:10] = light.direction / np.linalg.norm(light.direction)
        row[10] = np.cos(light.inner_cone)
        row[11] = np.cos(light.outer_cone)
        row[12] = light.range if light.range else 0.0
        if light.kind == "directional":  # the disc's angular radius a as sin(a / 2), and
            # the farthest its penumbra reaches past the hard shadow's edge: an occluder at
            # most the scene's size away
            row[13] = np.sin(light.angular_diameter / 4)
            row[14] = scene.size * np.tan(light.angular_diameter / 2)
        rows.append(row)
    return np.array(rows, np.float32).reshape(-1, 16)


def direct_rays(texels: int, lights: int, mapped: int, light_samples: int,
                shadows: bool, shadow_samples: int = 1) -> int:
    """Shadow rays of the direct pass: for each punctual light not served by a shadow map
    (`mapped`), the probes of its shadow (SHADOW_PROBES, or the one ray of shadow_samples = 1;
    texels near a shadow's edge cast shadow_samples more, not counted here), plus the
    area-light samples; none where the plan proves nothing occludes. What a plan expects:
    direct_light counts the rays it cast (fewer where a light is behind the surface, more
    near edges)."""
    per_light = min(SHADOW_PROBES, shadow_samples)
    return texels * ((lights - mapped) * per_light + light_samples) if shadows else 0


@dataclass
class Emitters:
    rows: np.ndarray  # (M, 16): v0, v1, v2, Le, area, two-sided, area pdf
    cdf: np.ndarray  # (M,) cumulative power, ending at 1
    power: float  # total emitted power (W-like units: Le x area x pi)
    tri_pdf: np.ndarray  # (F,) a light sample's area pdf on each triangle (0: emits nothing)


def emitters(scene: Scene, triangles: np.ndarray, material: np.ndarray) -> Emitters:
    """The emissive triangles among `triangles` (F, 3, 3) with material indices (F,)."""
    le = np.array([m.emission * (m.emission_texture.mean(axis=(0, 1))
                                 if m.emission_texture is not None else 1.0)
                   for m in scene.materials]).reshape(-1, 3)
    two = np.array([m.double_sided for m in scene.materials])
    emit = np.nonzero(np.any(le[material] > 0, axis=1))[0]
    tri_pdf = np.zeros(len(triangles), np.float32)
    if not len(emit):
        return Emitters(np.zeros((0, 16), np.float32), np.zeros(0, np.float32), 0.0, tri_pdf)
    t = triangles[emit]
    area = triangle_areas(t)
    lum = le[material[emit]] @ LUMINANCE
    sides = np.where(two[material[emit]], 2.0, 1.0)
    power = lum * area * sides
    keep = power > 0
    rows = np.zeros((int(keep.sum()), 16), np.float32)
    rows[:, 0:9] = t[keep].reshape(-1, 9)
    rows[:, 9:12] = le[material[emit][keep]]
    rows[:, 12] = area[keep]
    rows[:, 13] = two[material[emit][keep]]
    total = power[keep].sum()
    # p_pick / area = luminance x sides / total: the area pdf as a function of the point alone
    rows[:, 14] = (lum * sides)[keep] / total
    tri_pdf[emit[keep]] = rows[:, 14]
    cdf = np.cumsum(power[keep]) / total
    cdf[-1] = 1.0
    return Emitters(rows, cdf.astype(np.float32), float(np.pi * total), tri_pdf)


def direct_light(rt: Runtime, bvh, samples, eps: float, lights: np.ndarray, em: Emitters,
                 light_samples: int, seed: int, shadows: bool = True,
                 texels: tuple[int, int] | None = None,
                 maps: tuple | None = None,
                 mis_lights: int = 0, mis_directions: int = 0,
                 mis_sampling: int = 0, shadow_samples: int = 1,
                 footprints: tuple | None = None, want_vector: bool = False
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, int]:
    """(E (n, 3), variance (n,), irradiance vector (n, 3, 3) or None, the shadow rays cast)
    of the direct light at the texel samples [first, first + n)
    (`texels`; default all); `lights`: pack_lights of the scene; `maps`: shadow_map_args of the
    shadow maps that replace the directional lights' shadow rays (gi.trace.shadow_map; None:
    every light casts rays). `mis_directions` > 0: area-light samples
    are weighted as `mis_lights` of them against that many gather directions of estimator
    `mis_sampling` (gi.bake.mis). `shadow_samples` > 1: shadow rays over each texel's
    footprint and a sun's disc; `footprints`: the device buffers (frames, frame count, texel
    triangles, texel centres) of gi.bake.footprint, None: every ray leaves the sample point.
    `want_vector`: also the irradiance vector V = integral L w dw (axis, colour), for
    directional lightmaps (gi.sh.lightmap)."""
    first, count = texels if texels is not None else (0, len(samples.position))
    if maps is None:
        maps = shadow_map_args(rt, None, len(lights))
    prg = get_program(rt, "direct.cl")
    e = np.empty((count, 3), np.float32)
    var = np.empty(count, np.float32)
    e_buf, v_buf = device_buffer(rt, e.nbytes), device_buffer(rt, var.nbytes)
    vec = np.empty((count, 3, 3), np.float32) if want_vector else None
    vec_buf = device_buffer(rt, vec.nbytes if want_vector else 16)
    cast = np.empty(count, np.uint32)  # the shadow rays each texel cast
    cast_buf = device_buffer(rt, cast.nbytes)
    dummy = np.zeros(16, np.float32)
    light_buf = to_device(rt, lights if len(lights) else dummy)
    rows, cdf = (to_device(rt, em.rows if len(em.rows) else dummy),
                 to_device(rt, em.cdf if len(em.cdf) else dummy[:1]))
    rays = max(1, len(lights) * shadow_samples + light_samples)  # at most, a texel
    if footprints is None:  # no footprints: the kernel reads none of these buffers
        none = to_device(rt, dummy)
        footprints = (none, 0, none, none)
    frames, n_frames, texel_tri, texel_centre = footprints
    for offset, n in launch_ranges(count, rays):  # random numbers hash the texel: same result
        prg.direct_light(rt.queue, *spread(n), *bvh.kernel_args(), samples.position_buf,
                         samples.geo_normal_buf, samples.normal_buf, np.uint32(first + offset),
                         np.uint32(n), np.float32(eps), light_buf, np.int32(len(lights)),
                         rows, cdf, np.int32(len(em.rows)), np.int32(light_samples),
                         np.int32(shadows), *maps, np.int32(mis_lights),
                         np.int32(mis_directions), np.int32(mis_sampling),
                         np.int32(shadow_samples), frames, np.int32(n_frames), texel_tri,
                         texel_centre, np.uint32(seed), e_buf, v_buf, np.int32(want_vector),
                         vec_buf, cast_buf)
        cl.enqueue_copy(rt.queue, e[offset:offset + n], e_buf)  # blocking: Ctrl-C answered
        cl.enqueue_copy(rt.queue, var[offset:offset + n], v_buf)
        cl.enqueue_copy(rt.queue, cast[offset:offset + n], cast_buf)
        if want_vector:
            cl.enqueue_copy(rt.queue, vec[offset:offset + n], vec_buf)
    return e, var, vec, int(cast.sum(dtype=np.int64))
