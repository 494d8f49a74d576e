"""L_lm projection of an environment map (paper eq. 6) as a device reduction.

    L_lm = sum_i L(i) Y_lm(i) d omega(i)

Two methods give the same sums (kernels/sh_project.cl):
- ``table``: read the precomputed Y_lm d omega table (the paper's way, (3 + K) * 4 bytes a texel);
- ``onthefly``: evaluate Y_lm and d omega from each texel's index (12 bytes a texel).
`scripts/bench_sh_projection.py` measures which wins on a device (docs/benchmarks.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from gi.core.errors import GiError
from gi.core.runtime import Runtime, check_allocation, device_buffer, get_program, to_device
from gi.envmap.layout import Layout, directions, solid_angles
from gi.sh.basis import basis_f64, check_lmax, coeff_count
from gi.sh.tables import layout_defines, ylm_dw_table

METHODS = ("onthefly", "table")


@dataclass(frozen=True)
class Launch:
    """How the reduction is spread over the device (kernels/sh_project.cl)."""

    global_size: int
    local_size: int | None  # None: the runtime picks
    wg_reduce: bool  # reduce each work-group in local memory before writing partials
    simd: bool  # 8 texels a step in float8 (needs a row width that is a multiple of 8)


def default_launch(rt: Runtime, layout: Layout) -> Launch:
    """CPUs: 32 work-items per core, each summing a contiguous run in float8 (PoCL runs
    work-groups on threads and does not vectorise across work-items, so SIMD is written out).
    GPUs: 64-wide groups, 4 per compute unit, one texel per work-item step, reduced in local
    memory so the partials stay few."""
    units = max(int(rt.device.max_compute_units), 1)
    row = 2 * layout.n if layout.kind == "equirect" else layout.n
    if rt.is_cpu:
        return Launch(units * 32, None, False, row % 8 == 0)
    return Launch(units * 4 * 64, 64, True, False)


class Projector:
    """Projects maps of one layout to L_lm at one lmax; keeps the program and scratch buffers."""

    def __init__(self, rt: Runtime, layout: Layout, lmax: int, method: str = "onthefly",
                 launch: Launch | None = None):
        if method not in METHODS:
            raise GiError(f"unknown projection method {method!r}: use {' or '.join(METHODS)}")
        self.rt, self.layout, self.lmax, self.method = rt, layout, check_lmax(lmax), method
        self.k = coeff_count(self.lmax)
        self.launch = launch or default_launch(rt, layout)
        defines = layout_defines(layout, self.lmax) | {
            "PROJECT_FROM_TABLE": int(method == "table"),
            "PROJECT_WG_REDUCE": int(self.launch.wg_reduce),
            "PROJECT_SIMD": int(self.launch.simd),
        }
        self.program = get_program(rt, "sh_project.cl", defines)
        lsize = self.launch.local_size
        self.n_partials = (self.launch.global_size // lsize if self.launch.wg_reduce
                           else self.launch.global_size)
        self.partial = device_buffer(rt, 4 * 3 * self.k * self.n_partials)
        self.out = device_buffer(rt, 4 * 3 * self.k)
        self.table = None
        if method == "table":
            check_allocation(rt, 4 * self.k * layout.texel_count, "the map resolution or lmax")
            self.table = to_device(rt, ylm_dw_table(rt, layout, self.lmax).ylm_dw)

    def enqueue(self, rgb: cl.Buffer) -> cl.Event:
        """Project a device buffer of T x 3 float32 radiances; the result lands in self.out."""
        args = [rgb, np.uint32(self.layout.n)]
        if self.table is not None:
            args.append(self.table)
        if self.launch.wg_reduce:
            args.append(cl.LocalMemory(4 * self.launch.local_size))
        args.append(self.partial)
        q, lsize = self.rt.queue, self.launch.local_size
        self.program.sh_project(q, (self.launch.global_size,), lsize and (lsize,), *args)
        return self.program.sh_project_finish(q, (3 * self.k,), None, self.partial,
                                              np.uint32(self.n_partials), self.out)

    def result(self) -> np.ndarray:
        coeffs = np.empty((self.k, 3), np.float32)
        cl.enqueue_copy(self.rt.queue, coeffs, self.out)
        return coeffs.astype(np.float64)

    def project(self, texels: np.ndarray) -> np.ndarray:
        """(K, 3) L_lm of (T, 3) radiances in this layout's texel order."""
        texels = np.ascontiguousarray(texels, dtype=np.float32).reshape(-1, 3)
        if len(texels) != self.layout.texel_count:
            raise GiError(
                f"{len(texels)} texels given, a {self.layout.kind} map of size "
                f"{self.layout.n} has {self.layout.texel_count}"
            )
        self.enqueue(to_device(self.rt, texels))
        return self.result()


def project(rt: Runtime, texels: np.ndarray, layout: Layout, lmax: int,
            method: str = "onthefly") -> np.ndarray:
    """(K, 3) L_lm of an environment map given as (T, 3) texels of `layout`."""
    return Projector(rt, layout, lmax, method).project(texels)


def project_f64(texels: np.ndarray, layout: Layout, lmax: int) -> np.ndarray:
    """The float64 numpy reference of `project` (vectorised, for tests and benchmarks)."""
    weights = np.asarray(texels, np.float64).reshape(-1, 3) * solid_angles(layout)[:, None]
    return basis_f64(directions(layout), lmax).T @ weights
