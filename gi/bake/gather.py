"""The Monte Carlo gather (paper §6.4, eq. 11; kernels/gather.cl): trace once, bounce many.

`trace_record` casts every texel's N directions once and records where each lands (4 bytes a
ray), and where the bake draws lit-surface samples (gi.bake.lit) traces those too; `bounce`
turns a radiosity atlas B = rho E / pi into the next irradiance by reading that record, so
every bounce after the first costs a gather, not a trace.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from dataclasses import dataclass

from gi.bake.lit import LitSurfaces
from gi.bake.record import landing_valid, record_bytes
from gi.core.errors import GiError
from gi.core.runtime import (Runtime, check_allocation, device_buffer, get_program,
                             launch_ranges, spread, to_device)

# the kernels' sampling modes (kernels/sampling.cl's SAMPLING_COSINE, _UNIFORM, _GLOBAL)
ESTIMATORS = {"cosine": 0, "uniform": 1}
GLOBAL_DIRECTIONS = 2  # gather_bounce's mode for gi.bake.peel's records


@dataclass
class Traced:
    """A traced unit of the record, on the device (None: not made)."""

    record: cl.Buffer  # (count, jn) uint32 landing texels
    # (count, jn) float32 d^2 / cos at the hits lit samples could draw or emitters' (MIS)
    geom: cl.Buffer | None = None
    lit_index: cl.Buffer | None = None  # (count, m) uint32 lit samples' targets seen
    lit_weight: cl.Buffer | None = None  # (count, m) float32 their w_l cos / p_l

    def buffers(self) -> dict[str, cl.Buffer]:
        return {k: v for k, v in self.__dict__.items() if v is not None}


def trace_record(rt: Runtime, bvh, samples, layout, two_sided: np.ndarray, eps: float,
                 directions: int, estimator: str, seed: int, progress=None,
                 texels: tuple[int, int] | None = None,
                 batch: tuple[int, int] | None = None,
                 valid: np.ndarray | None = None,
                 geom: np.ndarray | None = None,
                 winner: np.ndarray | None = None) -> Traced:
    """The record of where each gather ray lands, on the device: rows of texels
    [first, first + count) (`texels`, default all), directions [j0, j0 + jn) of `directions`
    (`batch`, default all): one work unit, or the whole bake. `valid` (H * W uint8): 0 at
    texels the leak guard rejected (gi.bake.leak_guard), which samples do not land on.
    `geom` (F,) > 0 on emitting triangles: also d^2 / cos where a ray hits one (float32, the
    record's layout; 0 elsewhere), for MIS (gi.bake.mis). `winner` (H * W int32, the triangle
    each texel's footprint lies on): d^2 / cos also where a lit-surface sample could have drawn
    the point (gi.bake.lit), whatever the lights."""
    first, count = texels if texels is not None else (0, len(samples.position))
    j0, jn = batch if batch is not None else (0, directions)
    want = geom is not None or winner is not None
    check_allocation(rt, record_bytes(count, jn, want),
                     "BakeSettings.directions or BakeSettings.resolution")
    need = record_bytes(count, jn)  # each of the record and its geometry
    prg = get_program(rt, "gather.cl")
    record = device_buffer(rt, need)
    geom_buf = device_buffer(rt, need if want else 4)
    if want:  # 0 where neither strategy needs it: such entries are never written
        cl.enqueue_fill_buffer(rt.queue, geom_buf, np.float32(0), 0, need)
    tri_emit = to_device(rt, np.ascontiguousarray(geom if geom is not None else
                                                  np.zeros(len(layout.uv)), np.float32))
    winner_buf = to_device(rt, np.ascontiguousarray(winner if winner is not None else
                                                    np.zeros(1), np.int32))
    tri_uv = to_device(rt, layout.uv.astype(np.float32))
    sided = to_device(rt, np.ascontiguousarray(two_sided, np.uint8))
    valid_buf = to_device(rt, landing_valid(layout, valid))
    for offset, n in launch_ranges(count, jn, pieces=32):  # 32 at least, for progress
        start = first + offset
        prg.gather_trace(rt.queue, *spread(n), *bvh.kernel_args(), tri_uv, sided,
                         samples.position_buf, samples.geo_normal_buf, samples.normal_buf,
                         np.uint32(start), np.uint32(n), np.uint32(first), np.uint32(j0),
                         np.uint32(jn), np.float32(eps), np.uint32(directions),
                         np.int32(ESTIMATORS[estimator]), np.uint32(seed), valid_buf,
                         np.int32(layout.width),
                         np.int32(layout.height), record, np.int32(want), tri_emit, geom_buf,
                         winner_buf, np.int32(winner is not None))
        rt.queue.finish()  # here Ctrl-C is answered
        if progress:
            progress(start + n - first, count)
    if not want:
        geom_buf.release()
    return Traced(record, geom_buf if want else None)


def trace_lit(rt: Runtime, bvh, samples, width: int, eps: float, directions: int,
              estimator: str, seed: int, lit: LitSurfaces, lit_samples: int,
              texels: tuple[int, int] | None = None) -> tuple[cl.Buffer, cl.Buffer]:
    """(targets seen, their weights w_l cos / p_l): `lit_samples` lit-surface samples of
    `lit` for each texel of rows [first, first + count) (`texels`, default all), weighed
    against `directions` gather directions (kernels/gather.cl's lit_trace)."""
    first, count = texels if texels is not None else (0, len(samples.position))
    m = lit_samples
    check_allocation(rt, 8 * count * m, "BakeSettings.lit_samples")
    prg = get_program(rt, "gather.cl")
    index, weight = device_buffer(rt, 4 * count * m), device_buffer(rt, 4 * count * m)
    args = (*target_args(rt, lit), to_device(rt, lit.two_sided), to_device(rt, lit.pdf),
            np.int32(width), *opening_args(rt, lit), np.uint32(m), index, weight)
    for offset, n in launch_ranges(count, m, pieces=8):
        prg.lit_trace(rt.queue, *spread(n), *bvh.kernel_args(), samples.position_buf,
                      samples.geo_normal_buf, samples.normal_buf, np.uint32(first + offset),
                      np.uint32(n), np.uint32(first), np.float32(eps), np.uint32(directions),
                      np.int32(ESTIMATORS[estimator]), np.uint32(seed), *args)
        rt.queue.finish()
    return index, weight


@dataclass
class LitRecord:
    """What a bounce reads of the lit-surface samples: their targets and count, the atlas
    width and ray offset they were drawn with, and trace_lit's targets seen and weights."""

    targets: LitSurfaces
    samples: int
    width: int
    eps: float
    index: cl.Buffer
    weight: cl.Buffer


def target_args(rt: Runtime, lit: LitSurfaces) -> tuple:
    """The kernels' lit_point arguments: cdf, count, frames, triangles, texels, normals."""
    return (to_device(rt, lit.cdf), np.uint32(lit.count), to_device(rt, lit.frames),
            to_device(rt, lit.triangle), to_device(rt, lit.texel), to_device(rt, lit.normal))


def opening_args(rt: Runtime, lit: LitSurfaces) -> tuple:
    """The kernels' Openings arguments (gi.bake.openings): the box, where the cells' targets
    begin, the cells and their area pdfs."""
    return (to_device(rt, lit.box), np.uint32(lit.texels), to_device(rt, lit.cell_of),
            to_device(rt, lit.cell_pdf))


def bounce(rt: Runtime, record: cl.Buffer, samples, directions: int, estimator: str,
           seed: int, env: tuple[np.ndarray, np.ndarray], radiosity: np.ndarray,
           e_direct: np.ndarray, first: int = 0,
           global_directions: np.ndarray | None = None, mis_lights: int = -1,
           mis_directions: int = 0,
           geom: cl.Buffer | None = None, emission: cl.Buffer | None = None,
           emit_pdf: cl.Buffer | None = None, want_vector: bool = False,
           lit: "LitRecord | None" = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(E, variance of its gather estimate, the gather's irradiance vector (T, 3, 3) or None:
    `want_vector`) from the record and B = rho E_prev / pi, for the
    len(e_direct) texels from `first` on (the record holds their rows, all directions).
    `global_directions` (N, 3): the record is gi.bake.peel's, made along those directions.
    `mis_lights` >= 0: emitted light at the landing texels counts, weighted as `mis_directions`
    gather samples against that many light samples (gi.bake.mis), through `geom`
    (trace_record's), `emission` and `emit_pdf`. `lit`: where lit-surface samples were
    drawn."""
    if estimator not in ESTIMATORS:
        raise GiError(f"unknown estimator {estimator!r}: use cosine or uniform")
    mode = ESTIMATORS[estimator] if global_directions is None else GLOBAL_DIRECTIONS
    dirs = (np.zeros(3, np.float32) if global_directions is None
            else np.ascontiguousarray(global_directions, np.float32))
    count = len(e_direct)
    prg = get_program(rt, "gather.cl")
    e = np.empty((count, 3), np.float32)
    var = np.empty(count, np.float32)
    e_buf, v_buf = device_buffer(rt, e.nbytes), device_buffer(rt, var.nbytes)
    vec = np.empty((count, 3, 3), np.float32) if want_vector else None
    vec_buf = device_buffer(rt, vec.nbytes if want_vector else 16)
    if mis_lights >= 0 and (geom is None or emission is None or emit_pdf is None):
        raise ValueError("MIS needs the record's geometry, the emission and the pdf atlases")
    if lit is not None and geom is None:
        raise ValueError("lit-surface samples need the record's geometry")
    dummy = device_buffer(rt, 16)
    if lit is not None:
        cdf, targets, frames, tri, texel, normal = target_args(rt, lit.targets)
        lit_args = (to_device(rt, lit.targets.pdf_atlas), np.uint32(lit.samples), lit.index,
                    lit.weight, texel, cdf, targets, frames, tri, normal, np.int32(lit.width),
                    np.float32(lit.eps), *opening_args(rt, lit.targets))
    else:
        lit_args = (dummy, np.uint32(0), dummy, dummy, dummy, dummy, np.uint32(0), dummy,
                    dummy, dummy, np.int32(0), np.float32(0),
                    to_device(rt, np.zeros(7, np.float32)), np.uint32(0), dummy, dummy)
    prg.gather_bounce(rt.queue, *spread(count), record, samples.normal_buf,
                      samples.geo_normal_buf, np.uint32(first), np.uint32(count),
                      np.uint32(directions), np.int32(mode), np.uint32(seed),
                      to_device(rt, dirs), to_device(rt, env[0]), to_device(rt, env[1]),
                      to_device(rt, np.ascontiguousarray(radiosity, np.float32)),
                      to_device(rt, np.ascontiguousarray(e_direct, np.float32)),
                      np.int32(mis_lights), np.int32(mis_directions),
                      *(buf if buf is not None else dummy for buf in (geom, emission, emit_pdf)),
                      e_buf, v_buf, np.int32(want_vector), vec_buf, samples.position_buf,
                      *lit_args)
    cl.enqueue_copy(rt.queue, e, e_buf)
    cl.enqueue_copy(rt.queue, var, v_buf)
    if want_vector:
        cl.enqueue_copy(rt.queue, vec, vec_buf)
    return e, var, vec
