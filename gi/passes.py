"""The bake's traced passes as work units: pure functions of a `BakeJob` and a range.

A `BakeJob` is everything the direct, trace and bounce kernels read, as plain arrays (the BVH
included): a pure function of scene and settings. A unit is one of

    direct(first, count)                 E and variance of the direct light, texels [first, +count)
    trace(first, count, j0, jn)          the record of directions [j0, +jn) for those texels
    bounce(record rows, first, B, E_d)   one gather over the record (all directions of the rows)

Every texel's random numbers hash its global index, so a unit computes exactly what the whole
bake computes for its texels, and results joined in texel order are the single-process bake
bit for bit. `DevicePasses` runs units on one device (this process's, or a Dask worker's:
gi.distributed).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pyopencl as cl

from .bake import Samples, upload_samples
from .direct import Emitters, direct_light
from .gather import bounce, trace_record
from .runtime import Runtime, to_device
from .shadow_map import ShadowMaps, shadow_map_args
from .trace import BVH, BVHArrays, bvh_to_device


@dataclass
class BakeJob:
    position: np.ndarray  # (T, 3) texel samples
    normal: np.ndarray  # (T, 3)
    geo_normal: np.ndarray  # (T, 3)
    tri_uv: np.ndarray  # (F, 3, 2) lightmap UVs in texels
    width: int
    height: int
    two_sided: np.ndarray  # (F,) uint8
    eps: float
    lights: np.ndarray  # gi.direct.pack_lights
    emitters: Emitters
    light_samples: int
    shadows: bool
    directions: int
    estimator: str
    seed: int
    env: tuple  # gi.gather.environment_params
    shadow_maps: ShadowMaps | None = None  # --shadows map: the directional lights' maps
    global_directions: np.ndarray | None = None  # --visibility peel: its record's directions
    landing_valid: np.ndarray | None = None  # (H * W) uint8: 0 at texels the leak guard rejected
    bvh: BVHArrays | None = None  # set when the job leaves this process
    name: str = ""  # its key(), set when the job leaves this process

    @property
    def texels(self) -> int:
        return len(self.position)

    def key(self) -> str:
        """Identifies the job on a worker (its device buffers are made once per key)."""
        h = hashlib.sha256()
        for a in (self.position, self.normal, self.tri_uv, self.lights, self.emitters.rows):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((self.eps, self.light_samples, self.shadows, self.directions,
                       self.estimator, self.seed, self.width, self.height)).encode())
        if self.landing_valid is not None:
            h.update(self.landing_valid.tobytes())
        if self.shadow_maps is not None:
            h.update(self.shadow_maps.depth.tobytes())
            h.update(repr(self.shadow_maps.settings).encode())
        if self.bvh is not None:
            h.update(self.bvh.nodes.tobytes())
        return h.hexdigest()[:24]


class DevicePasses:
    """Units of one job on one device; buffers uploaded once."""

    def __init__(self, rt: Runtime, job: BakeJob, bvh: BVH | None = None,
                 samples: Samples | None = None):
        self.rt, self.job = rt, job
        self.bvh = bvh if bvh is not None else bvh_to_device(rt, job.bvh)
        self.samples = samples if samples is not None else upload_samples(rt, Samples(
            np.arange(job.texels), job.position, job.normal, job.geo_normal,
            np.zeros_like(job.position), np.zeros_like(job.position)))
        self.maps = shadow_map_args(rt, job.shadow_maps, len(job.lights))  # uploaded once
        # the two things trace_record reads from an atlas layout
        self.layout = SimpleNamespace(uv=job.tri_uv, width=job.width, height=job.height)

    # units: ranges of texels (and of directions), as a worker runs them

    def direct_range(self, first: int, count: int) -> tuple[np.ndarray, np.ndarray]:
        j = self.job
        return direct_light(self.rt, self.bvh, self.samples, j.eps, j.lights, j.emitters,
                            j.light_samples, j.seed, j.shadows, (first, count), self.maps)

    def trace_range(self, first: int, count: int, j0: int, jn: int,
                    progress=None) -> cl.Buffer:
        j = self.job
        return trace_record(self.rt, self.bvh, self.samples, self.layout, j.two_sided, j.eps,
                            j.directions, j.estimator, j.seed, progress, (first, count),
                            (j0, jn), j.landing_valid)

    def trace_host(self, first: int, count: int, j0: int, jn: int) -> np.ndarray:
        """(count, jn) uint32: a trace unit's record, for shipping."""
        buf = self.trace_range(first, count, j0, jn)
        out = np.empty((count, jn), np.uint32)
        cl.enqueue_copy(self.rt.queue, out, buf)
        buf.release()
        return out

    def bounce_range(self, record, first: int, radiosity: np.ndarray,
                     e_direct: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`record`: the rows of texels [first, first + len(e_direct)), all directions: a
        device buffer or a host array (count, directions)."""
        j = self.job
        if isinstance(record, np.ndarray):
            record = to_device(self.rt, np.ascontiguousarray(record, np.uint32))
        return bounce(self.rt, record, self.samples, j.directions, j.estimator, j.seed, j.env,
                      radiosity, e_direct, first, j.global_directions)

    # the whole bake, as gi.bake.bake calls it (gi.distributed.DaskPasses has the same four)

    def direct(self) -> tuple[np.ndarray, np.ndarray]:
        return self.direct_range(0, self.job.texels)

    def trace(self, progress=None):
        return self.trace_range(0, self.job.texels, 0, self.job.directions, progress)

    def bounce(self, record, radiosity: np.ndarray,
               e_direct: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.bounce_range(record, 0, radiosity, e_direct)

    def record_to_host(self, record) -> np.ndarray | None:
        """The record as an array for the stage cache (None where it cannot be kept)."""
        out = np.empty(self.job.texels * self.job.directions, np.uint32)
        cl.enqueue_copy(self.rt.queue, out, record)
        return out

    def record_from_host(self, host: np.ndarray):
        return to_device(self.rt, host)
