"""Probe capture (paper §5.2.2; kernels/capture.cl): dual-paraboloid maps seen from points,
by ray casting the static scene, and their L_lm by the SH projection (gi.sh.project).

`Capturer` keeps everything on the device between updates, so one probe update is two kernel
launches (capture, projection) and a read-back of (lmax+1)^2 x 3 floats.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from gi.core.runtime import Runtime, device_buffer, get_program, spread, to_device
from gi.envmap.environment import environment_params
from gi.envmap.layout import Layout, solid_angles
from gi.scene.model import Environment
from gi.sh.basis import coeff_count
from gi.sh.project import Projector
from gi.sh.tables import layout_defines


@dataclass
class Capture:
    coeffs: np.ndarray  # (P, K, 3) L_lm of each probe
    backface_fraction: np.ndarray  # (P,) share of the sphere's texels that saw a back face


class Capturer:
    """Captures and projects probes of one baked scene (its BVH and radiance atlas)."""

    def __init__(self, rt: Runtime, bvh, tri_uv: np.ndarray, two_sided: np.ndarray,
                 radiance: np.ndarray, environment: Environment, size: int = 128,
                 lmax: int = 2):
        self.rt, self.bvh, self.layout, self.lmax = rt, bvh, Layout("paraboloid", size), lmax
        self.prg = get_program(rt, "capture.cl", layout_defines(self.layout, lmax))
        self.tri_uv = to_device(rt, np.ascontiguousarray(tri_uv, np.float32))
        self.two_sided = to_device(rt, np.ascontiguousarray(two_sided, np.uint8))
        h, w = radiance.shape[:2]
        self.size_wh = (w, h)
        self.radiance = to_device(rt, np.ascontiguousarray(radiance, np.float32))
        params, image = environment_params(environment)
        self.env_params, self.env_map = to_device(rt, params), to_device(rt, image)
        self.texels = device_buffer(rt, 12 * self.layout.texel_count)
        self.backfaces = device_buffer(rt, 4)
        self.projector = Projector(rt, self.layout, lmax)
        self.inside_texels = self._inside_texels()

    def _inside_texels(self) -> int:

        return int(np.count_nonzero(solid_angles(self.layout) > 0))

    def enqueue(self, position) -> None:
        """Capture and project one probe; the coefficients land in self.projector.out."""
        q = self.rt.queue
        cl.enqueue_fill_buffer(q, self.backfaces, np.int32(0), 0, 4)
        p = np.asarray(position, np.float32)
        self.prg.capture_probe(q, *spread(self.layout.texel_count, 64), *self.bvh.kernel_args(),
                               self.tri_uv, self.two_sided, self.radiance,
                               np.int32(self.size_wh[0]), np.int32(self.size_wh[1]),
                               self.env_params, self.env_map, p[0], p[1], p[2],
                               np.uint32(self.layout.n), self.texels, self.backfaces)
        self.projector.enqueue(self.texels)

    def capture(self, positions: np.ndarray) -> Capture:
        """Every probe at `positions` enqueued, each one's results copied aside on the device,
        and read back once: the device never waits for the host between probes."""
        positions = np.asarray(positions, float).reshape(-1, 3)
        n, k, q = len(positions), coeff_count(self.lmax), self.rt.queue
        coeffs = np.empty((n, k, 3), np.float32)
        count = np.empty(n, np.int32)
        coeff_buf, count_buf = device_buffer(self.rt, max(coeffs.nbytes, 4)), \
            device_buffer(self.rt, max(count.nbytes, 4))
        for i, p in enumerate(positions):
            self.enqueue(p)
            cl.enqueue_copy(q, coeff_buf, self.projector.out, dst_offset=i * 12 * k,
                            byte_count=12 * k)
            cl.enqueue_copy(q, count_buf, self.backfaces, dst_offset=4 * i, byte_count=4)
        if n:
            cl.enqueue_copy(q, coeffs, coeff_buf)
            cl.enqueue_copy(q, count, count_buf)
        return Capture(coeffs.astype(np.float64), count / self.inside_texels)

    def texel_radiance(self) -> np.ndarray:
        """(2 n^2, 3) radiance of the last capture (for tests and previews)."""
        out = np.empty((self.layout.texel_count, 3), np.float32)
        cl.enqueue_copy(self.rt.queue, out, self.texels)
        return out
