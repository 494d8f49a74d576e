"""Direct light per texel (paper §6.2 by shadow rays or shadow maps; kernels/direct.cl).

Punctual lights come from the scene (`KHR_lights_punctual`, the scene file's sun); area lights
are the static emissive triangles, picked in proportion to their power (Le luminance x area,
twice for double-sided) and sampled uniformly on their area.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from gi.core.runtime import Runtime, device_buffer, get_program, spread, to_device
from gi.scene.model import Scene, triangle_areas
from gi.trace.shadow_map import ShadowMaps, shadow_map_args

LIGHT_KIND = {"directional": 0, "point": 1, "spot": 2}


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
        rows.append(row)
    return np.array(rows, np.float32).reshape(-1, 16)


@dataclass
class Emitters:
    rows: np.ndarray  # (M, 16): v0, v1, v2, Le, area, two-sided
    cdf: np.ndarray  # (M,) cumulative power, ending at 1
    power: float  # total emitted power (W-like units: Le x area x pi)


def emitters(scene: Scene, triangles: np.ndarray, material: np.ndarray) -> Emitters:
    """The emissive triangles among `triangles` (F, 3, 3) with material indices (F,)."""
    le = np.array([m.emission * (m.emission_texture.mean(axis=(0, 1))
                                 if m.emission_texture is not None else 1.0)
                   for m in scene.materials]).reshape(-1, 3)
    two = np.array([m.double_sided for m in scene.materials])
    emit = np.nonzero(np.any(le[material] > 0, axis=1))[0]
    if not len(emit):
        return Emitters(np.zeros((0, 16), np.float32), np.zeros(0, np.float32), 0.0)
    t = triangles[emit]
    area = triangle_areas(t)
    lum = le[material[emit]] @ np.array([0.2126, 0.7152, 0.0722])
    sides = np.where(two[material[emit]], 2.0, 1.0)
    power = lum * area * sides
    keep = power > 0
    rows = np.zeros((int(keep.sum()), 16), np.float32)
    rows[:, 0:9] = t[keep].reshape(-1, 9)
    rows[:, 9:12] = le[material[emit][keep]]
    rows[:, 12] = area[keep]
    rows[:, 13] = two[material[emit][keep]]
    cdf = np.cumsum(power[keep]) / power[keep].sum()
    cdf[-1] = 1.0
    return Emitters(rows, cdf.astype(np.float32), float(np.pi * power[keep].sum()))


def direct_light(rt: Runtime, bvh, samples, eps: float, lights: np.ndarray, em: Emitters,
                 light_samples: int, seed: int, shadows: bool = True,
                 texels: tuple[int, int] | None = None,
                 maps: ShadowMaps | tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(E (n, 3), variance (n,)) of the direct light at the texel samples [first, first + n)
    (`texels`; default all); `lights`: pack_lights of the scene; `maps`: shadow maps that
    replace the directional lights' shadow rays (gi.trace.shadow_map; or their shadow_map_args,
    uploaded once by a caller that runs many ranges)."""
    first, count = texels if texels is not None else (0, len(samples.position))
    if not isinstance(maps, tuple):
        maps = shadow_map_args(rt, maps, len(lights))
    prg = get_program(rt, "direct.cl")
    e = np.empty((count, 3), np.float32)
    var = np.empty(count, np.float32)
    e_buf, v_buf = device_buffer(rt, e.nbytes), device_buffer(rt, var.nbytes)
    dummy = np.zeros(16, np.float32)
    prg.direct_light(rt.queue, *spread(count), *bvh.kernel_args(), samples.position_buf,
                     samples.geo_normal_buf, samples.normal_buf, np.uint32(first),
                     np.uint32(count),
                     np.float32(eps), to_device(rt, lights if len(lights) else dummy),
                     np.int32(len(lights)),
                     to_device(rt, em.rows if len(em.rows) else dummy),
                     to_device(rt, em.cdf if len(em.cdf) else dummy[:1]),
                     np.int32(len(em.rows)), np.int32(light_samples), np.int32(shadows),
                     *maps, np.uint32(seed),
                     e_buf, v_buf)
    cl.enqueue_copy(rt.queue, e, e_buf)
    cl.enqueue_copy(rt.queue, var, v_buf)
    return e, var
