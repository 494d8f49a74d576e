"""Depth separation (paper §6.3, after Hachisuka 2005; kernels/peel.cl): the gather record
without rays.

`--visibility peel` replaces the traced gather: for each of N global directions d_j (a
stratified sphere set, rotated by the seed) the static triangles are rasterised orthographically
along d_j into depth layers, and every texel takes, as sample j, the layer just beyond it along
+-d_j (the sign on its surface's side). The result is the same 4-byte record gi.bake.gather traces,
so bounces, the stage cache and the outputs do not change; the estimator is uniform over each
texel's hemisphere (gather.cl's `global` mode).

Each pixel of a projection (`resolution` a side, 2R/res for a scene of bounding radius R)
lists every triangle that touches it (conservative rasterisation), and a texel picks among
its pixel's layers by their exact depth at its own projection: so visibility is exactly what a
ray along the same direction finds, as long as no pixel holds more than `layers` triangles.
More are dropped and counted (`PeelRecord.overflow`): a lower resolution rasterises faster
but needs more layers. The method's own error is that every texel shares the N directions
(a structured error rather than noise) and the uniform estimator's larger variance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from gi.bake.record import landing_valid, record_bytes
from gi.core.errors import SettingError
from gi.core.runtime import (Runtime, check_allocation, device_buffer, get_program, spread,
                             to_device)
from gi.trace.ortho import bounding_sphere, ortho_frame, raster_sizes


@dataclass(frozen=True)
class PeelSettings:
    resolution: int = 256  # pixels per side of each direction's projection
    layers: int = 64  # depth layers kept per pixel

    def check(self) -> "PeelSettings":
        if not 16 <= self.resolution <= 8192:
            raise SettingError("PeelSettings.resolution", self.resolution, "use 16 .. 8192")
        if not 1 <= self.layers <= 256:
            raise SettingError("PeelSettings.layers", self.layers, "use 1 .. 256")
        return self


@dataclass
class PeelRecord:
    record: cl.Buffer  # (T, N) uint32, as gi.bake.gather.trace_record's
    directions: np.ndarray  # (N, 3) the global directions d_j
    overflow: int  # fragments dropped because a pixel had more than `layers`


def global_directions(n: int, seed: int) -> np.ndarray:
    """(n, 3) float32 directions uniform on the sphere: a Hammersley set turned by a rotation
    drawn from the seed (so a new seed is an independent stratified set)."""
    j = np.arange(n)
    bits = np.array([int(f"{k:032b}"[::-1], 2) for k in j], np.float64) / 2.0 ** 32
    u = np.c_[(j + 0.5) / n, bits]
    z = 1 - 2 * u[:, 0]
    r = np.sqrt(np.maximum(1 - z * z, 0))
    phi = 2 * np.pi * u[:, 1]
    d = np.c_[r * np.cos(phi), r * np.sin(phi), z]
    q = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))[0]
    return (d @ q.T).astype(np.float32)


def peel_record(rt: Runtime, triangles: np.ndarray, samples, layout, two_sided: np.ndarray,
                eps: float, directions: np.ndarray, settings: PeelSettings,
                valid: np.ndarray | None = None, progress=None) -> PeelRecord:
    """Sample j of every texel along +-directions[j]; `triangles` (F, 3, 3) in layout order;
    `valid` as gi.bake.gather.trace_record's."""
    settings.check()
    res, layers = settings.resolution, settings.layers
    texels, n = len(samples.position), len(directions)
    check_allocation(rt, record_bytes(texels, n), "BakeSettings.directions or BakeSettings.resolution")
    check_allocation(rt, 4 * res * res * layers, "PeelSettings.resolution or PeelSettings.layers")
    prg = get_program(rt, "peel.cl")
    q = rt.queue
    tris = np.ascontiguousarray(triangles, np.float32)
    tri_buf = to_device(rt, tris)
    uv_buf = to_device(rt, np.ascontiguousarray(layout.uv, np.float32))
    sided = to_device(rt, np.ascontiguousarray(two_sided, np.uint8))
    valid_buf = to_device(rt, landing_valid(layout, valid))
    dir_buf = to_device(rt, np.ascontiguousarray(directions, np.float32))
    count = device_buffer(rt, 4 * res * res)
    slot = device_buffer(rt, 4 * res * res * layers)
    overflow = to_device(rt, np.zeros(1, np.uint32), writable=True)
    record = device_buffer(rt, record_bytes(texels, n))
    centre, radius = bounding_sphere(tris.astype(np.float64))
    for j, d in enumerate(directions):
        frame = to_device(rt, ortho_frame(d, centre, radius, res))
        cl.enqueue_fill_buffer(q, count, np.uint32(0), 0, 4 * res * res)
        prg.peel_rasterize(q, *raster_sizes(len(tris)), tri_buf, np.int32(len(tris)), frame,
                           np.int32(layers), count, slot, overflow)
        prg.peel_visible(q, *spread(texels), frame, dir_buf, np.uint32(j), np.uint32(n),
                         tri_buf, uv_buf, sided, samples.position_buf, samples.geo_normal_buf,
                         samples.normal_buf, np.uint32(0), np.uint32(texels), np.float32(eps),
                         np.int32(layers), count, slot, valid_buf, np.int32(layout.width),
                         np.int32(layout.height), record)
        if progress and (j + 1) % max(1, n // 32) == 0:
            q.finish()
            progress(j + 1, n)
    dropped = np.zeros(1, np.uint32)
    cl.enqueue_copy(q, dropped, overflow)
    return PeelRecord(record, directions, int(dropped[0]))
