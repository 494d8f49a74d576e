#!/usr/bin/env python
"""Benchmark: the GI bake of `cornell` and `room`, 256 directions, 3 bounces, at 256^2 and
512^2: time per pass, the gather's Mrays/s, and embree (embreex) tracing the same rays in the
same run (a sample of the gather's rays, made by the bake's own kernel).

    .venv/bin/python scripts/bench_bake.py --write docs/bench-bake.md
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchlib import command_line, publish  # noqa: E402

from gi.bake import BakeSettings, bake  # noqa: E402
from gi.bake.samples import ray_offset
from gi.core.runtime import device_buffer, get_program, get_runtime, spread  # noqa: E402
from gi.scene.builtin import load_builtin  # noqa: E402
from gi.trace.bvh import build_bvh  # noqa: E402


def gather_rays(rt, result, count: int):
    """`count` of the bake's own gather rays, from texels spread over the atlas."""
    s = result.samples
    n_dirs = result.settings.directions
    texels = max(1, min(count // n_dirs, len(s.texel)))
    stride = len(s.texel) // texels
    prg = get_program(rt, "gather.cl")
    org_buf = device_buffer(rt, 12 * texels * n_dirs)
    dir_buf = device_buffer(rt, 12 * texels * n_dirs)
    prg.gather_rays(rt.queue, *spread(texels * n_dirs), s.position_buf, s.geo_normal_buf,
                    s.normal_buf, np.uint32(stride), np.float32(ray_offset(result.scene, s)),
                    np.uint32(n_dirs), np.int32(0), np.uint32(result.settings.seed),
                    np.uint32(texels * n_dirs), org_buf, dir_buf)
    import pyopencl as cl

    org = np.empty((texels * n_dirs, 3), np.float32)
    dirs = np.empty_like(org)
    cl.enqueue_copy(rt.queue, org, org_buf)
    cl.enqueue_copy(rt.queue, dirs, dir_buf)
    return org, dirs, org_buf, dir_buf


def _embree_worker(tris, org, dirs, barrier, out) -> None:
    """One process's share: its own embree scene, then its rays traced after the barrier."""
    import embreex.rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, tris)
    scene.run(org[:1000], dirs[:1000], output=1)  # built and warm
    barrier.wait()
    t = time.perf_counter()
    scene.run(org, dirs, output=1)
    out.put(time.perf_counter() - t)


def embree_all_cores(tris: np.ndarray, org: np.ndarray, dirs: np.ndarray,
                     processes: int | None = None) -> float:
    """Mrays/s of embree using the whole machine as gi does: a process a core, each with the
    scene, the rays split between them, timed from a common start to the last to finish
    (embreex's `run` loops over rays in one thread)."""
    import multiprocessing as mp
    import os

    n = processes or os.cpu_count() or 1
    ctx = mp.get_context("fork")
    barrier, out = ctx.Barrier(n), ctx.Queue()
    parts = np.array_split(np.arange(len(org)), n)
    procs = [ctx.Process(target=_embree_worker, args=(tris.astype(np.float32), org[p],
                                                      dirs[p], barrier, out)) for p in parts]
    for p in procs:
        p.start()
    seconds = max(out.get(timeout=600) for _ in procs)
    for p in procs:
        p.join()
    return len(org) / seconds / 1e6


def ratio_to_embree(rt, result, count: int) -> tuple[float, float, float]:
    """(gi Mrays/s, embree Mrays/s on one core, embree on all cores) on the same rays, each
    kernel-only / call-only."""
    import embreex.rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    from gi.atlas.raster import triangle_arrays

    tris, _, _ = triangle_arrays(result.scene, result.atlas.layout)
    org, dirs, org_buf, dir_buf = gather_rays(rt, result, count)
    bvh = build_bvh(rt, tris)
    n = len(org)
    prg = get_program(rt, "trace.cl")
    outs = [device_buffer(rt, 4 * n), device_buffer(rt, 4 * n), device_buffer(rt, 8 * n)]
    args = (*bvh.kernel_args(), org_buf, dir_buf, np.uint32(n), np.float32(0.0),
            np.float32(-1.0), np.int32(0), *outs)
    prg.trace_rays(rt.queue, *spread(n), *args).wait()
    t = time.perf_counter()
    prg.trace_rays(rt.queue, *spread(n), *args).wait()
    t_gi = time.perf_counter() - t
    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, tris.astype(np.float32))
    scene.run(org[:1000], dirs[:1000], output=1)
    t = time.perf_counter()
    scene.run(org, dirs, output=1)
    t_em = time.perf_counter() - t
    return n / t_gi / 1e6, n / t_em / 1e6, embree_all_cores(tris, org, dirs)


def run(resolutions, directions: int, bounces: int, sample_rays: int):
    rt = get_runtime()
    rows = []
    for name in ("cornell", "room"):
        for res in resolutions:
            scene = load_builtin(f"builtin:{name}")
            settings = BakeSettings(resolution=res, directions=directions, bounces=bounces)
            t = time.perf_counter()
            result = bake(rt, scene, settings)
            total = time.perf_counter() - t
            gi_mr, em_mr, em_all = ratio_to_embree(rt, result, sample_rays)
            tm = result.timings
            rows.append(dict(name=name, res=res, texels=len(result.samples.texel), total=total,
                             **tm, mrays=result.rays["gather"] / tm["trace_s"] / 1e6,
                             gi_mr=gi_mr, em_mr=em_mr, em_all=em_all))
            print(f"{name} {res}: {total:.1f} s, gather {rows[-1]['mrays']:.2f} Mrays/s, "
                  f"same rays: gi {gi_mr:.2f} embree {em_mr:.2f} (one core), {em_all:.2f} "
                  "(all cores)", file=sys.stderr)
    return rt, rows


def bvh_build_time(rt, subdivisions: int = 8) -> tuple[int, float]:
    """(triangles, seconds) of building the BVH of an icosphere (8: 1.3 M triangles)."""
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    tris = np.asarray(ico.vertices)[np.asarray(ico.faces)]
    build_bvh(rt, tris[:1000])  # kernels built once
    return len(tris), build_bvh(rt, tris).seconds


def report(rt, rows, command: str, directions: int, bounces: int,
           build: tuple[int, float]) -> str:
    lines = [
        "# Benchmark: the GI bake",
        "",
        f"Made by `{command}` on {rt.label} ({platform.machine()}); {directions} directions, "
        f"{bounces} bounces. Times in seconds; the first bake of a run includes kernel builds. "
        "'same rays' traces a sample of the gather's own rays with gi's kernel (PoCL, every "
        "core) and with embree (embreex) in this run: in one process (embreex's `run` is one "
        "thread), and on all cores as gi runs (a process a core, each with the scene, the rays "
        "split; timed from a common start to the last to finish). The ratio that matters is "
        "the last column.",
        "",
        "| scene | atlas | texels | total | atlas | bvh | direct | trace | bounces | gather "
        "Mrays/s | same rays: gi | embree, 1 core | embree, all cores | gi / embree all cores |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['name']} | {r['res']}² | {r['texels']} | {r['total']:.2f} | "
            f"{r['atlas_s']:.2f} | {r['bvh_s']:.2f} | {r['direct_s']:.2f} | {r['trace_s']:.2f} "
            f"| {r['bounces_s']:.2f} | {r['mrays']:.2f} | {r['gi_mr']:.2f} | {r['em_mr']:.2f} | "
            f"{r['em_all']:.2f} | {r['gi_mr'] / r['em_all']:.2f} |")
    lines += ["", f"BVH build of a {build[0]:,}-triangle icosphere: {build[1]:.2f} s (Morton codes "
              "and sort on the host, tree and boxes on the device, 4-wide collapse)."]
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--resolutions", default="256,512")
    p.add_argument("--directions", type=int, default=256)
    p.add_argument("--bounces", type=int, default=3)
    p.add_argument("--sample-rays", type=int, default=2_000_000)
    p.add_argument("--write")
    args = p.parse_args()
    res = [int(r) for r in args.resolutions.split(",")]
    rt, rows = run(res, args.directions, args.bounces, args.sample_rays)
    text = report(rt, rows, command_line("bench_bake.py", sys.argv[1:]), args.directions,
                  args.bounces, bvh_build_time(rt))
    publish(text, args.write)


if __name__ == "__main__":
    main()
