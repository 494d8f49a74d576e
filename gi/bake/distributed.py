"""Bake on a Dask cluster (dask.distributed): gi's work units, Dask's scheduler.

    gi-bake bake SCENE --workers 2                     a local cluster of 2 processes
    gi-bake bake SCENE --cluster tcp://host:8786       a running scheduler
    gi-bake batch A.glb B.glb ... --cluster tcp://host:8786 -o OUT

This process (the client) loads the scene, builds the atlas and the BVH, and sends the
gi.bake.passes.BakeJob (texel samples, the BVH, lights, emitters, environment) to every worker once
(`scatter(broadcast=True)`). The units (gi.bake.passes):

- direct: one per atlas tile (TILE_TEXELS texels);
- trace: one per tile x direction batch (BATCH_DIRECTIONS); the records stay in the workers'
  memory as Dask futures, never travelling back;
- bounce: one per tile and bounce, run where that tile's records are; the radiosity atlas
  B = rho E / pi is broadcast once per bounce; the client joins E in texel order, dilates B
  and decides when `auto` bounces stop, exactly as gi.bake.pipeline.bake does.

Every texel's random numbers hash its global index, so units compute what the single-process
bake computes: on the same kind of device the result is the same bit for bit (tests compare
with ==). Faults: Dask keeps each unit's lineage; if a worker dies mid-bake, the records it
held are traced again elsewhere and the output is unchanged. Workers need gi installed (the
same version) and an OpenCL device; each takes `$GI_DEVICE`, or with several GPUs the one its
worker number picks.
"""

from __future__ import annotations

import logging
import os
import threading
from contextlib import contextmanager

import numpy as np
import pyopencl as cl

from gi.bake.lit import LitSurfaces
from gi.bake.passes import (BakeJob, DevicePasses, Direct, Gathered, PassesFactory, Progress,
                            gather_rays, lit_rays)
from gi.bake.record import Record
from gi.core.errors import GiError, SettingError
from gi.core.runtime import get_runtime, list_devices
from gi.trace.bvh import bvh_to_host

TILE_TEXELS = 16384
BATCH_DIRECTIONS = 64
CONNECT_TIMEOUT_S = 20

# --- on the workers -------------------------------------------------------------------------

_device_passes: dict[str, DevicePasses] = {}  # per worker process: one job's device buffers
_lock = threading.Lock()  # one OpenCL queue per process: units run one at a time


def _worker_device() -> str | None:
    """$GI_DEVICE, or with several GPUs the one this worker's number picks."""
    if os.environ.get("GI_DEVICE"):
        return None  # get_runtime reads it
    gpus = [i for i, d in enumerate(list_devices()) if d.type & cl.device_type.GPU]
    try:
        from distributed import get_worker

        number = int(get_worker().name)
    except (ValueError, TypeError):
        return None
    return str(gpus[number % len(gpus)]) if len(gpus) > 1 else None


def _passes(job: BakeJob) -> DevicePasses:
    passes = _device_passes.get(job.name)
    if passes is None:
        _device_passes.clear()  # a new job: the last one's buffers go
        passes = _device_passes[job.name] = DevicePasses(get_runtime(_worker_device()), job)
    return passes


def unit_direct(job: BakeJob, first: int, count: int):
    with _lock:
        return _passes(job).direct_range(first, count)


def unit_trace(job: BakeJob, lit: LitSurfaces | None, first: int, count: int, j0: int,
               jn: int) -> dict[str, np.ndarray]:
    with _lock:
        return _passes(job).trace_host(first, count, j0, jn, lit)


def unit_bounce(job: BakeJob, lit: LitSurfaces | None, first: int, radiosity: np.ndarray,
                e_direct: np.ndarray, sources: bool, vector: bool,
                *batches: dict[str, np.ndarray]):
    # the direction batches side by side; the lit-surface samples come with the first batch
    parts = {name: np.concatenate([b[name] for b in batches], axis=1)
             for name in batches[0] if name not in ("lit_index", "lit_weight")}
    parts.update({name: batches[0][name] for name in ("lit_index", "lit_weight")
                  if name in batches[0]})
    with _lock:
        return _passes(job).bounce_range(parts, first, radiosity, e_direct, lit, sources,
                                         vector)


# --- on the client --------------------------------------------------------------------------


def joined(parts: list[np.ndarray | None]) -> np.ndarray | None:
    """The units' per-texel arrays in texel order; None where the units made none."""
    return None if parts[0] is None else np.concatenate(parts)


def units(count: int, size: int) -> list[tuple[int, int]]:
    """[(first, n)] covering range(count) in pieces of at most `size`."""
    return [(first, min(size, count - first)) for first in range(0, count, size)]


class DaskPasses:
    """The Passes of a job (gi.bake.passes), as units on a Dask cluster."""

    def __init__(self, client, rt, job: BakeJob, bvh, tile_texels: int = TILE_TEXELS,
                 batch_directions: int = BATCH_DIRECTIONS, progress: Progress | None = None):
        job.bvh = bvh_to_host(rt, bvh)
        job.name = job.key()
        self.client, self.job, self.progress = client, job, progress
        self.tiles = units(job.texels, tile_texels)
        self.batches = units(job.directions, batch_directions)
        self.job_future = client.scatter(job, broadcast=True, hash=False)
        self.bounces = 0
        self.units_run = 0
        self.lit_future = None  # the last record's lit-surface targets, on every worker

    def _key(self, kind: str, *parts) -> str:
        return "-".join(["gi", kind, self.job.name, *map(str, parts)])

    def _gather(self, futures: list, what: str) -> list:
        """Results in submission order, with a progress bar over units."""
        from distributed import as_completed  # dask: heavy, imported where used

        done = 0
        for _ in as_completed(futures):
            done += 1
            if self.progress:
                self.progress(what, done, len(futures))
        self.units_run += len(futures)
        return self.client.gather(futures)

    def direct(self) -> Direct:
        futures = [self.client.submit(unit_direct, self.job_future, first, n, retries=3,
                                      key=self._key("direct", first)) for first, n in self.tiles]
        parts = self._gather(futures, "direct")
        return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                joined([p[2] for p in parts]), sum(p[3] for p in parts))

    def record(self, progress: Progress | None = None,
               lit: LitSurfaces | None = None) -> Record:
        """Futures of every tile's record batches (they stay on the workers); progress is
        this object's, over units. `lit` is sent to every worker once, for the bounces too."""
        self.lit_future = None if lit is None else self.client.scatter(lit, broadcast=True,
                                                                        hash=False)
        futures = [[self.client.submit(unit_trace, self.job_future, self.lit_future, first, n,
                                       j0, jn, retries=3, key=self._key("trace", first, j0))
                    for j0, jn in self.batches] for first, n in self.tiles]
        from distributed import wait

        flat = [f for row in futures for f in row]
        if self.progress:
            self._gather(flat, "trace")  # counts them; results are not fetched here
        else:
            wait(flat)
            self.units_run += len(flat)
        m = self.job.lit_samples if lit is not None else 0
        return Record(futures, gather_rays(self.job.texels, self.job.directions, True) +
                      lit_rays(self.job.texels, m), lit=lit)

    def bounce(self, record: Record, radiosity: np.ndarray, e_direct: np.ndarray,
               sources: bool = True, vector: bool = False) -> Gathered:
        self.bounces += 1
        b = self.client.scatter(radiosity, broadcast=True, hash=False)
        futures = [self.client.submit(unit_bounce, self.job_future, self.lit_future, first, b,
                                      e_direct[first:first + n], sources, vector, *batches,
                                      retries=3,
                                      key=self._key("bounce", self.bounces, first))
                   for (first, n), batches in zip(self.tiles, record.data)]
        parts = self._gather(futures, "bounce")
        return Gathered(np.concatenate([p[0] for p in parts]),
                        np.concatenate([p[1] for p in parts]),
                        vector=joined([p[2] for p in parts]))

    def record_to_host(self, record: Record) -> None:
        return None  # the records live on the workers; nothing is cached on this machine

    def record_from_host(self, host: dict[str, np.ndarray],
                         lit: LitSurfaces | None = None) -> None:
        return None  # and a cached record is not shipped to them: they trace their own

    def release(self, record: Record) -> None:
        """The workers drop the record's batches (nothing reads them again)."""
        self.client.cancel([f for row in record.data for f in row])


@contextmanager
def dask_client(address: str | None = None, workers: int | None = None,
                timeout: float = CONNECT_TIMEOUT_S):
    """A Client of the scheduler at `address` (given up after `timeout` seconds), or of a new
    local cluster of `workers` processes (one thread each), closed afterwards."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise GiError("distributed bakes need dask.distributed: pip install distributed") \
            from None
    if not 0 < timeout < 86400:  # also NaN
        raise SettingError("connect_timeout", timeout, "seconds, above 0 and below a day")
    cluster = None
    try:
        if address:
            client = Client(address, timeout=timeout)
        else:
            if workers is None or workers < 1:
                raise SettingError("workers", workers, "at least 1")
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
            client = Client(cluster)
    except (OSError, TimeoutError) as err:
        raise GiError(f"cannot reach the Dask scheduler at {address}: {err}") from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def dask_passes(client, progress: Progress | None = None, tile_texels: int = TILE_TEXELS,
                batch_directions: int = BATCH_DIRECTIONS, visibility: str = "rays"
                ) -> PassesFactory:
    """The `passes` gi.bake.pipeline.bake takes: its passes as units on `client`'s cluster."""
    if visibility != "rays":
        raise SettingError("BakeSettings.visibility", visibility,
                           "depth separation runs on one device, not on a cluster")

    def make(rt, job, bvh, samples):
        return DaskPasses(client, rt, job, bvh, tile_texels, batch_directions, progress)

    return make
