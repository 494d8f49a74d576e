"""The bake's traced passes behind one interface, `Passes`, and the job they work on.

A `BakeJob` is everything the direct, trace and bounce kernels read, as plain arrays (the BVH
included): a pure function of scene and settings. Every way of running a bake implements
`Passes` over a job:

    direct()                   E and variance of the direct light at every texel, and its
                               irradiance vector where the job is directional (else None)
    record(progress, lit)      where each gather sample lands (traced once, or depth-separated),
                               with the job's lit-surface samples of `lit` (gi.bake.lit)
    bounce(record, B, E_d)     one gather over the record, a `Gathered`: E = E_d + gather(B),
                               with the environment and (MIS-weighted) the emitters the record
                               lands on; sources=False: of B alone; vector=True (a directional
                               job's last bounce): the gather's irradiance vector too
    record_to_host(record)     the record as arrays for the stage cache (None: not kept)
    record_from_host(arrays)   a cached record back (None: this way cannot use it)
    release(record)            the record's memory freed (it is not read again)

- `DevicePasses`: on one device (this process's, or a Dask worker's);
- `PeelPasses`: the same, with the record made by depth separation (paper §6.3, gi.bake.peel);
- `gi.bake.sparse.InterpolatedPasses`: the gather at a sparse set of texels, blended between;
- `gi.bake.distributed.DaskPasses`: units on a Dask cluster.

A caller never looks past these methods: what a pass learned comes back in what it returns.

Units are ranges of texels (and of directions). Every texel's random numbers hash its global
index, so a unit computes exactly what the whole bake computes for its texels, and results
joined in texel order are the single-process bake bit for bit.

The counting rules of a bake live with the passes, once, for the bake, `check_work` and the
planner's estimate alike: here how many area-light samples a texel gets and how many rays the
gather casts; the direct pass's rays in gi.bake.direct (`direct_rays`), the survey's in
gi.bake.leak_guard (`survey_rays`), the lights a shadow map serves in gi.trace.shadow_map
(`mapped_lights`), a record's bytes in gi.bake.record (`record_bytes`), the lit-surface
samples a texel draws in gi.bake.lit (`lit_samples_per_texel`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Callable, Protocol

import numpy as np
import pyopencl as cl

from gi.bake.direct import Emitters, direct_light
from gi.bake.gather import LitRecord, Traced, bounce, trace_lit, trace_record
from gi.bake.lit import LitSurfaces
from gi.bake.mis import MIS
from gi.bake.peel import PeelSettings, peel_record
from gi.bake.record import Record
from gi.bake.samples import Samples, upload_samples
from gi.core.runtime import Runtime, to_device
from gi.trace.bvh import BVH, BVHArrays, bvh_to_device
from gi.trace.shadow_map import ShadowMaps, shadow_map_args

Progress = Callable[[str, int, int], None]  # (pass name, done, total)
# kernels/environment.cl's parameters of no environment at all (kind 0), and a dummy map
NO_ENVIRONMENT = (np.zeros(16, np.float32), np.zeros((1, 3), np.float32))


# --- the counting rules -------------------------------------------------------------------


LIGHT_SHARE = 4  # by default a texel draws one area-light sample per this many directions


def light_samples_per_texel(requested: int | None, directions: int, emitter_count: int,
                            area_lights: bool) -> int:
    """Area-light samples each texel gets where the plan samples area lights and there is an
    emitter to sample (else none): the requested number, or by default one per LIGHT_SHARE
    gather directions, so that the one knob (directions) moves the light samples' error with
    the gather's (both estimates stratified, both falling as one budget grows). A quarter:
    every texel draws its own light samples, the gather runs at a fifth of them and is
    blended between, so its noise is what the eye sees (docs/bench-flip.md: on
    builtin:cornell 512 directions and 128 light samples are 1.6x lower in FLIP than 256 and
    256, and lower in mean error, in the same time)."""
    if not (emitter_count and area_lights):
        return 0
    return max(directions // LIGHT_SHARE, 1) if requested is None else requested


def gather_rays(texels: int, directions: int, traced: bool) -> int:
    """Rays of the gather record: one per texel and direction where they are traced (not
    for depth separation, nor a record from the stage cache)."""
    return texels * directions if traced else 0


def lit_rays(texels: int, lit_samples: int) -> int:
    """Shadow rays of the lit-surface samples (gi.bake.lit): one per texel and sample."""
    return texels * lit_samples


# --- the job ------------------------------------------------------------------------------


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
    lights: np.ndarray  # gi.bake.direct.pack_lights
    emitters: Emitters
    light_samples: int
    shadows: bool
    directions: int
    estimator: str
    seed: int
    env: tuple  # gi.envmap.environment.environment_params
    shadow_maps: ShadowMaps | None = None  # --shadows map: the directional lights' maps
    global_directions: np.ndarray | None = None  # --visibility peel: its record's directions
    landing_valid: np.ndarray | None = None  # (H * W) uint8: 0 at texels the leak guard rejected
    mis: MIS | None = None  # emitters seen by both light samples and the gather (gi.bake.mis)
    emission: np.ndarray | None = None  # (H * W, 3) Le over the atlas, for MIS
    emit_pdf: np.ndarray | None = None  # (H * W,) a light sample's area pdf, for MIS
    shadow_points: np.ndarray | None = None  # (T, 3) where texels look the maps up
    # shadow rays per punctual light over each texel's footprint and a sun's disc (direct.cl),
    # and the footprints (gi.bake.footprint): a row per triangle, each texel's triangle and
    # centre in the atlas
    shadow_samples: int = 1
    frames: np.ndarray | None = None  # (F, 16) float32
    texel_tri: np.ndarray | None = None  # (T,) int32
    texel_centre: np.ndarray | None = None  # (T, 2) float32
    # directional lightmaps: the passes also return the irradiance vector (gi.sh.lightmap)
    directional: bool = False
    lit_samples: int = 0  # lit-surface samples a texel draws (gi.bake.lit)
    winner: np.ndarray | None = None  # (H * W) int32 the triangle of each texel's footprint
    bvh: BVHArrays | None = None  # set when the job leaves this process
    name: str = ""  # its key(), set when the job leaves this process

    @property
    def texels(self) -> int:
        return len(self.position)

    def subset(self, index: np.ndarray, **changes) -> "BakeJob":
        """The job for texels `index` only (with other sample counts or seed: `changes`)."""
        per_texel = {name: None if getattr(self, name) is None else getattr(self, name)[index]
                     for name in ("shadow_points", "texel_tri", "texel_centre")}
        fields = dict(self.__dict__, position=self.position[index], normal=self.normal[index],
                      geo_normal=self.geo_normal[index], name="", **per_texel)
        fields.update(changes)
        return BakeJob(**fields)

    def key(self) -> str:
        """Identifies the job on a worker (its device buffers are made once per key)."""
        h = hashlib.sha256()
        for a in (self.position, self.normal, self.tri_uv, self.lights, self.emitters.rows):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((self.eps, self.light_samples, self.shadows, self.directions,
                       self.estimator, self.seed, self.width, self.height, self.mis,
                       self.shadow_samples, self.directional, self.lit_samples)).encode())
        for a in (self.landing_valid, self.emission, self.emit_pdf, self.frames, self.texel_tri,
                  self.texel_centre):
            if a is not None:
                h.update(a.tobytes())
        if self.shadow_maps is not None:
            h.update(self.shadow_maps.depth.tobytes())
            h.update(repr(self.shadow_maps.settings).encode())
        if self.bvh is not None:
            h.update(self.bvh.nodes.tobytes())
        return h.hexdigest()[:24]


# --- the interface ------------------------------------------------------------------------


@dataclass
class Gathered:
    """One gather over the record (`Passes.bounce`)."""

    irradiance: np.ndarray  # (T, 3) E = E_d + the gather's estimate
    variance: np.ndarray  # (T,) the gather estimate's variance (luminance)
    # where the gather ran at a subset of the texels only (gi.bake.sparse): its part of E at
    # those points (G, 3) and its variance there (G,); None where it ran at every texel
    at_points: tuple[np.ndarray, np.ndarray] | None = None
    # (T, 3, 3) the gather's part of the irradiance vector (axis, colour): directional jobs
    vector: np.ndarray | None = None


# direct(): (E (T, 3), its variance (T,), its irradiance vector (T, 3, 3) or None, the shadow
# rays cast)
Direct = tuple[np.ndarray, np.ndarray, "np.ndarray | None", int]


class Passes(Protocol):
    job: BakeJob

    def direct(self) -> Direct: ...

    def record(self, progress: Progress | None = None,
               lit: LitSurfaces | None = None) -> Record: ...

    def bounce(self, record: Record, radiosity: np.ndarray, e_direct: np.ndarray,
               sources: bool = True, vector: bool = False) -> Gathered: ...

    def record_to_host(self, record: Record) -> dict[str, np.ndarray] | None: ...

    def record_from_host(self, host: dict[str, np.ndarray],
                         lit: LitSurfaces | None = None) -> Record | None: ...

    def release(self, record: Record) -> None: ...


# makes the passes of a job: (runtime, job, the BVH on the device, the samples on the device
# or None: uploaded from the job)
PassesFactory = Callable[[Runtime, BakeJob, BVH, "Samples | None"], Passes]


class DevicePasses:
    """Units of one job on one device; buffers uploaded once."""

    def __init__(self, rt: Runtime, job: BakeJob, bvh: BVH | None = None,
                 samples: Samples | None = None):
        self.rt, self.job = rt, job
        self.bvh = bvh if bvh is not None else bvh_to_device(rt, job.bvh)
        self.samples = samples if samples is not None else upload_samples(rt, Samples(
            np.arange(job.texels), job.position, job.normal, job.geo_normal,
            np.zeros_like(job.position), np.zeros_like(job.position)))
        self.maps = shadow_map_args(rt, job.shadow_maps, len(job.lights),  # uploaded once
                                    job.shadow_points)
        self.mis = None if job.mis is None else (to_device(rt, job.emission),
                                                 to_device(rt, job.emit_pdf))
        self.footprints = None if job.frames is None else (
            to_device(rt, job.frames), len(job.frames), to_device(rt, job.texel_tri),
            to_device(rt, job.texel_centre))
        # the two things trace_record reads from an atlas layout
        self.layout = SimpleNamespace(uv=job.tri_uv, width=job.width, height=job.height)

    # units: ranges of texels (and of directions), as a worker runs them

    def direct_range(self, first: int, count: int) -> Direct:
        j = self.job
        return direct_light(self.rt, self.bvh, self.samples, j.eps, j.lights, j.emitters,
                            j.light_samples, j.seed, j.shadows, (first, count), self.maps,
                            *((j.mis.light_samples, j.mis.directions, j.mis.sampling) if j.mis
                              else (0, 0, 0)), j.shadow_samples, self.footprints,
                            j.directional)

    def trace_range(self, first: int, count: int, j0: int, jn: int,
                    progress: Callable[[int, int], None] | None = None,
                    lit: LitSurfaces | None = None) -> Traced:
        """The record of texels [first, first + count), directions [j0, j0 + jn): with d^2 /
        cos at each hit where the job weighs emitters by MIS or `lit` is given, and with
        `lit`'s samples in the batch that starts at direction 0."""
        j = self.job
        t = trace_record(self.rt, self.bvh, self.samples, self.layout, j.two_sided, j.eps,
                         j.directions, j.estimator, j.seed, progress, (first, count),
                         (j0, jn), j.landing_valid,
                         geom=j.emitters.tri_pdf if j.mis is not None else None,
                         winner=j.winner if lit is not None else None)
        if lit is not None and j0 == 0:
            t.lit_index, t.lit_weight = self.trace_lit(lit, first, count)
        return t

    def trace_lit(self, lit: LitSurfaces, first: int, count: int
                  ) -> tuple[cl.Buffer, cl.Buffer]:
        """The job's lit-surface samples of `lit` at texels [first, first + count)."""
        j = self.job
        return trace_lit(self.rt, self.bvh, self.samples, j.width, j.eps, j.directions,
                         j.estimator, j.seed, lit, j.lit_samples, (first, count))

    def trace_host(self, first: int, count: int, j0: int, jn: int,
                   lit: LitSurfaces | None = None) -> dict[str, np.ndarray]:
        """A trace unit's parts (Traced's, as (count, jn) or (count, m) arrays), for
        shipping."""
        return {name: self._to_host(buf, name, release=True).reshape(count, -1)
                for name, buf in self.trace_range(first, count, j0, jn, lit=lit)
                .buffers().items()}

    def _to_host(self, buf: cl.Buffer, name: str, release: bool = False) -> np.ndarray:
        host = np.empty(buf.size // 4, PART_TYPES[name])
        cl.enqueue_copy(self.rt.queue, host, buf)
        if release:
            buf.release()
        return host

    def bounce_range(self, parts: dict, first: int, radiosity: np.ndarray,
                     e_direct: np.ndarray, lit: LitSurfaces | None = None,
                     sources: bool = True, vector: bool = False
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(E, variance, the gather's irradiance vector or None) at texels [first, first +
        len(e_direct)), whose rows the record's `parts` (Traced's names) hold, all
        directions: device buffers or host arrays; `lit`: the targets of its lit samples."""
        j = self.job
        parts = {name: to_device(self.rt, np.ascontiguousarray(a, PART_TYPES[name]))
                 if isinstance(a, np.ndarray) else a for name, a in parts.items()}
        mis = j.mis if sources and self.mis is not None else None
        emission, emit_pdf = self.mis if mis is not None else (None, None)
        env = j.env if sources else NO_ENVIRONMENT
        drew = lit is not None and "lit_index" in parts
        return bounce(self.rt, parts["record"], self.samples, j.directions, j.estimator,
                      j.seed, env, radiosity, e_direct, first, j.global_directions,
                      mis.light_samples if mis else -1, mis.directions if mis else 0,
                      parts.get("geom") if mis or drew else None, emission, emit_pdf,
                      j.directional and sources and vector,
                      LitRecord(lit, j.lit_samples, j.width, j.eps, parts["lit_index"],
                                parts["lit_weight"]) if drew else None)

    # Passes

    def direct(self) -> Direct:
        return self.direct_range(0, self.job.texels)

    def record(self, progress: Progress | None = None,
               lit: LitSurfaces | None = None) -> Record:
        j = self.job
        lit = lit if j.lit_samples > 0 else None
        t = self.trace_range(0, j.texels, 0, j.directions,
                             progress and (lambda a, b: progress("trace", a, b)), lit)
        return Record(t.record, gather_rays(j.texels, j.directions, True) +
                      lit_rays(j.texels, j.lit_samples if lit is not None else 0), geom=t.geom,
                      lit=lit, lit_index=t.lit_index, lit_weight=t.lit_weight)

    def bounce(self, record: Record, radiosity: np.ndarray, e_direct: np.ndarray,
               sources: bool = True, vector: bool = False) -> Gathered:
        e, var, vec = self.bounce_range(record_parts(record), 0, radiosity, e_direct,
                                        record.lit, sources, vector)
        return Gathered(e, var, vector=vec)

    def record_to_host(self, record: Record) -> dict[str, np.ndarray] | None:
        out = {name: self._to_host(buf, name) for name, buf in record_parts(record).items()}
        if record.lit is not None:  # what its geometry holds, and which lights drew the rest
            out["lit_eligible"] = np.ones(1, np.uint8)
            out["lit_key"] = lit_key(record.lit)
        return out

    def record_from_host(self, host: dict[str, np.ndarray],
                         lit: LitSurfaces | None = None) -> Record | None:
        """A cached record, its lit-surface samples drawn anew where `lit` is not what drew
        them (a moved light: the directions' landings stay, the lights' samples do not)."""
        j = self.job
        lit = lit if j.lit_samples > 0 else None
        if (j.mis is not None or lit is not None) and "geom" not in host:
            return None  # kept by a bake without MIS: trace again
        if lit is not None and "lit_eligible" not in host:
            return None  # its geometry lacks the hits lit samples could draw
        record = Record(to_device(self.rt, host["record"]), 0, lit=lit)
        if j.mis is not None or lit is not None:
            record.geom = to_device(self.rt, host["geom"])
        if lit is None:
            return record
        if "lit_key" in host and np.array_equal(host["lit_key"], lit_key(lit)):
            record.lit_index = to_device(self.rt, host["lit_index"])
            record.lit_weight = to_device(self.rt, host["lit_weight"])
        else:
            record.lit_index, record.lit_weight = self.trace_lit(lit, 0, j.texels)
            record.rays = lit_rays(j.texels, j.lit_samples)
        return record

    def release(self, record: Record) -> None:
        for buf in record_parts(record).values():
            buf.release()


# a record's parts by name (gi.bake.gather.Traced) and their element types
PART_TYPES = {"record": np.uint32, "geom": np.float32, "lit_index": np.uint32,
              "lit_weight": np.float32}


def record_parts(record: Record) -> dict:
    """The parts a record holds (Traced's names), wherever they live."""
    parts = {"record": record.data, "geom": record.geom, "lit_index": record.lit_index,
             "lit_weight": record.lit_weight}
    return {k: v for k, v in parts.items() if v is not None}


def lit_key(lit: LitSurfaces) -> np.ndarray:
    """A digest of the lit-surface samples' distribution, as bytes."""
    h = hashlib.sha256()
    for a in (lit.cdf, lit.texel, lit.pdf, lit.cell_of):
        h.update(np.ascontiguousarray(a).tobytes())
    return np.frombuffer(h.digest(), np.uint8).copy()


class PeelPasses(DevicePasses):
    """DevicePasses whose record is made by depth separation along the job's global
    directions (paper §6.3) instead of rays; everything else is the same."""

    def __init__(self, rt: Runtime, job: BakeJob, bvh: BVH, samples: Samples | None,
                 tri_pos: np.ndarray, settings: PeelSettings):
        super().__init__(rt, job, bvh, samples)
        self.tri_pos, self.settings = tri_pos, settings

    def record(self, progress: Progress | None = None,
               lit: LitSurfaces | None = None) -> Record:
        j = self.job  # depth separation draws no lit-surface samples
        peeled = peel_record(self.rt, self.tri_pos, self.samples, self.layout, j.two_sided,
                             j.eps, j.global_directions, self.settings, j.landing_valid,
                             progress and (lambda a, b: progress("peel", a, b)))
        return Record(peeled.record, 0, peeled.overflow)
