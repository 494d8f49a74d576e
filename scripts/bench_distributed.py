#!/usr/bin/env python
"""Distributed bakes: units/s and the overhead of Dask against the single-process bake, all in
this run on this machine, then an estimate from the measured unit costs of a 100-machine
cluster on a 4096² atlas.

    .venv/bin/python scripts/bench_distributed.py [--scene builtin:room] [--resolution 256]
        [--write docs/bench-distributed.md]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchlib import command_line, median_time, publish  # noqa: E402

from gi.bake import BakeSettings, bake  # noqa: E402
from gi.bake.distributed import BATCH_DIRECTIONS, TILE_TEXELS, dask_client, dask_passes  # noqa: E402
from gi.core.runtime import get_runtime  # noqa: E402
from gi.scene.file import load_scene  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="builtin:room")
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--directions", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--write", default=None)
    args = ap.parse_args()
    rt = get_runtime()
    settings = BakeSettings(resolution=args.resolution, directions=args.directions, bounces=3)
    runs = {}

    def single():
        runs["single"] = bake(rt, load_scene(args.scene), settings)

    t_single = median_time(single, args.repeat)
    ref = runs["single"]
    texels = len(ref.samples.texel)
    rows = [("single process", 1, t_single, 0, "—")]
    unit_costs = {}
    for workers in (1, 2):
        with dask_client(workers=workers) as client:
            made = []

            def dist():
                factory = dask_passes(client)

                def make(rt_, job, bvh, samples):
                    made.append(factory(rt_, job, bvh, samples))
                    return made[-1]

                runs["dist"] = bake(rt, load_scene(args.scene), settings, passes=make)

            t = median_time(dist, args.repeat)
            same = np.array_equal(runs["dist"].irradiance, ref.irradiance)
            n_units = made[-1].units_run
            rows.append((f"Dask, {workers} worker{'s' * (workers > 1)}", workers, t, n_units,
                         "yes" if same else "NO"))
            unit_costs[workers] = (t, n_units, runs["dist"].timings, runs["dist"].rays["gather"])
    lines = ["# Distributed bakes (Dask)", "",
             f"`{command_line('bench_distributed.py', sys.argv[1:])}` on {rt.label}; "
             f"{args.scene} at {args.resolution}², {args.directions} directions, 3 bounces: "
             f"{texels:,} texels, units of {TILE_TEXELS:,} texels × {BATCH_DIRECTIONS} "
             "directions. Medians of "
             f"{args.repeat} bakes; every time from this run, on this 2-core machine (the "
             "workers share its two cores with each other and with the client).", "",
             "| run | workers | seconds | × single process | units | units/s | equal to "
             "single process (bit for bit) |", "|---|---|---|---|---|---|---|"]
    for name, workers, t, n, same in rows:
        lines.append(f"| {name} | {workers} | {t:.2f} | {t / t_single:.2f} | {n or '—'} | "
                     f"{n / t:.1f} | {same} |" if n else
                     f"| {name} | {workers} | {t:.2f} | 1.00 | — | — | — |")
    t1, n1, tm1, rays = unit_costs[1]  # rays: those traced (the sparse gather's points only)
    trace_rate = rays / max(tm1["trace_s"], 1e-9)  # rays/s of one worker through Dask
    overhead = t1 - t_single
    # the estimate: a 4096² atlas at this scene's fill, 256 directions, 3 bounces
    fill = texels / (ref.atlas.layout.width * ref.atlas.layout.height)
    big_texels = fill * 4096 ** 2
    big_rays = big_texels * args.directions
    machines = 100
    trace_s = big_rays / (trace_rate * machines)
    b_bytes = 4096 ** 2 * 12  # the radiosity atlas broadcast each bounce
    net = 1.25e9  # 10 Gbit/s from the client, an assumption (not measured here)
    broadcast_s = 3 * machines * b_bytes / net
    gather_s = 3 * big_texels * 16 / net
    lines += ["", "## What 100 machines would do with a 4096² atlas (an estimate)", "",
              f"From this run: one worker traces {trace_rate / 1e6:.2f} Mrays/s through Dask "
              f"(the trace units' wall time), and distribution costs {overhead:+.2f} s over "
              f"the single-process bake with one worker (scatter of the job, scheduling, "
              f"results). At this scene's atlas fill ({fill:.0%}) a 4096² atlas has "
              f"{big_texels / 1e6:.1f} M texels and {big_rays / 1e9:.2f} G gather rays at "
              f"{args.directions} directions with every texel gathered (the sparse gather "
              "traces a fraction of them: this bound is for `--indirect-spacing 1`).", "",
              f"- tracing on {machines} machines like this one: {trace_s:.1f} s "
              f"({big_rays / 1e9:.2f} G rays / ({machines} × {trace_rate / 1e6:.2f} Mrays/s)), "
              f"in {int(np.ceil(big_texels / TILE_TEXELS)) * int(np.ceil(args.directions / BATCH_DIRECTIONS)):,} "
              "trace units, so every machine has work;",
              f"- the radiosity atlas ({b_bytes / 2**20:.0f} MiB) broadcast to {machines} "
              f"machines for each of 3 bounces: {broadcast_s:.1f} s at an assumed 10 Gbit/s "
              f"from the client, and E coming back: {gather_s:.2f} s;",
              f"- so about {trace_s + broadcast_s + gather_s:.0f} s in all, of which the "
              f"broadcast is {broadcast_s / (trace_s + broadcast_s + gather_s):.0%}: past a few "
              "tens of machines the bounce broadcast, not tracing, sets the time. Sending each "
              "bounce unit only the part of B its tile's rays hit, or bouncing on the workers "
              "with a tree broadcast, is what would scale further; neither is built.", ""]
    publish("\n".join(lines), args.write)


if __name__ == "__main__":
    main()
