#!/usr/bin/env python
"""Benchmark: what a lightmap looks like for its time. FLIP (gi.output.perceptual: two views
rendered by gi-view, NVIDIA's FLIP) of `gi-bake bake` variants against a converged bake of the
same scene, each variant's whole command timed from start to exit, in one run:

- the default bake (the sparse gather, gi.bake.sparse, at the planner's spacing);
- the dense gather (every texel) at the directions that take about the same time;
- the default bake denoised (`--denoise`: OIDN's lightmap filter, chart by chart);
- the default bake with one shadow ray a texel and a hard sun (`--shadow-samples 1`), the
  direct light of before issue 30;
- the default bake at twice the directions;
- a second reference with another seed: how far two references are apart, the floor under
  every FLIP of the table.

The reference: 4x the directions, every texel gathered, another seed, the same bounces (so the
table measures the sampling's error, not the bounces' truncation).

    python scripts/bench_flip.py [--scene builtin:room] [--resolution 512] [--directions 256]
        [--bounces 3] [--write docs/bench-flip.md]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchlib import command_line, publish  # noqa: E402

from gi.output.perceptual import FlipJudge  # noqa: E402


def run_bake(spec: str, out: Path, flags: list[str]) -> float:
    """Seconds of `gi-bake bake` from start to exit."""
    cmd = [sys.executable, "-m", "gi", "bake", spec, "-o", str(out), "--quiet", "--no-preview",
           *flags]
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    seconds = time.perf_counter() - t
    if r.returncode != 0:
        sys.exit(f"bench_flip: {' '.join(cmd)} failed: {r.stderr.strip()}")
    return seconds


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="builtin:room")
    p.add_argument("--resolution", type=int, default=512)
    p.add_argument("--directions", type=int, default=256)
    p.add_argument("--bounces", default="3")
    p.add_argument("--write", default=None)
    args = p.parse_args(argv)
    base = ["--resolution", str(args.resolution), "--bounces", args.bounces]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ref_seconds = run_bake(args.scene, tmp / "reference",
                               [*base, "--directions", str(4 * args.directions),
                                "--indirect-spacing", "1", "--seed", "1001"])
        judge = FlipJudge(tmp / "reference", tmp / "renders")
        variants = [("default (sparse gather)", ["--directions", str(args.directions)])]
        default_s = run_bake(args.scene, tmp / "v0", [*base, *variants[0][1]])
        rows = [(variants[0][0], variants[0][1], default_s)]
        # the dense gather at the directions that fit the default's time: its rays scale with
        # directions, so one trial bake at the same directions gives the ratio
        trial = run_bake(args.scene, tmp / "trial", [*base, "--directions", str(args.directions),
                                                     "--indirect-spacing", "1"])
        dense = max(4, int(args.directions * default_s / trial))
        for name, flags in (
                (f"dense gather, {dense} directions (aimed at the default's time)",
                 ["--directions", str(dense), "--indirect-spacing", "1"]),
                ("default, denoised (--denoise)", ["--directions", str(args.directions),
                                                   "--denoise"]),
                ("default, one shadow ray a texel (--shadow-samples 1)",
                 ["--directions", str(args.directions), "--shadow-samples", "1"]),
                (f"default at {2 * args.directions} directions",
                 ["--directions", str(2 * args.directions)]),
                # the reference's own noise: a second reference, another seed, sets the floor
                ("a second reference (its seed another): the floor",
                 ["--directions", str(4 * args.directions), "--indirect-spacing", "1",
                  "--seed", "2002"])):
            rows.append((name, flags, run_bake(args.scene, tmp / f"v{len(rows)}",
                                               [*base, *flags])))
        lines = [
            "# Benchmark: what a lightmap looks like for its time (FLIP)", "",
            f"Made by `{command_line('bench_flip.py', argv)}`: `gi-bake bake {args.scene} "
            f"--resolution {args.resolution} --bounces {args.bounces}` variants, each command "
            "timed from start to exit (without its preview), and NVIDIA's FLIP between two "
            "views of it and of the reference as gi-view renders them (the reference's camera "
            "panned ±30°, its exposure; 0: the same image). The reference: "
            f"{4 * args.directions} directions at every texel, another seed ({ref_seconds:.0f} "
            "s). One run on this machine; compare within the table.", "",
            "| bake | s | / default's time | mean FLIP | FLIP per view | / default's FLIP |",
            "|---|---|---|---|---|---|"]
        first = None
        for k, (name, flags, seconds) in enumerate(rows):
            score = judge.judge(tmp / f"v{k}", f"v{k}")
            first = first or (seconds, score["flip_mean"])
            lines.append(f"| {name} | {seconds:.1f} | {seconds / first[0]:.2f} | "
                         f"{score['flip_mean']:.4f} | "
                         f"{', '.join(f'{v:.4f}' for v in score['flip_views'])} | "
                         f"{score['flip_mean'] / first[1]:.2f} |")
    publish("\n".join(lines) + "\n", args.write)


if __name__ == "__main__":
    main(sys.argv[1:])
