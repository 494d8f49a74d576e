#!/usr/bin/env python
"""Benchmark: what a lightmap looks like for its time. FLIP (gi.output.perceptual: two views
rendered by gi-view, NVIDIA's FLIP) of `gi-bake bake` variants against a converged bake of the
same scene, each variant's whole command timed from start to exit, in one run:

- the default bake (the sparse gather, gi.bake.sparse, at the planner's spacing);
- the dense gather (every texel) at the directions that take about the same time;
- the default bake denoised (`--denoise`: OIDN's lightmap filter, chart by chart);
- the default bake with one shadow ray a texel and a hard sun (`--shadow-samples 1`), the
  direct light of before issue 30;
- the default bake without lit-surface samples (`--lit-samples 0`, gi.bake.lit);
- the default bake at twice and four times the directions;
- with `--before FOLDER`, the same command baked by an earlier gi (a bake folder made there);
- one half of the reference against the other: how far two such bakes are apart.

The reference: the mean of two bakes of 4096 directions (--reference-directions), as many
area-light samples and shadow rays over each texel and the sun's disc, every texel gathered,
seeds of their own, the same bounces (so the table measures the sampling's
error, not the bounces' truncation). A reference of 4x the directions alone is not converged:
two of them are FLIP 0.025 apart on builtin:room 512^2, above the 0.020 that issue 30 asks for.

    python scripts/bench_flip.py [--scene builtin:room] [--resolution 512] [--directions 512]
        [--bounces 3] [--reference-directions 4096] [--reference FOLDER] [--before FOLDER]
        [--write docs/bench-flip.md]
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

from benchlib import REFERENCE_DIRECTIONS, command_line, converged_reference, publish  # noqa: E402,E501

from gi.bake.settings import BakeSettings  # noqa: E402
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
    p.add_argument("--directions", type=int, default=BakeSettings().directions)
    p.add_argument("--bounces", default="3")
    p.add_argument("--reference-directions", type=int, default=REFERENCE_DIRECTIONS,
                   help="each half of the reference's directions")
    p.add_argument("--before", type=Path, default=None,
                   help="a bake folder of the same command made by an earlier gi")
    p.add_argument("--reference", type=Path, default=None,
                   help="a folder to keep the reference in, or take it from where an earlier "
                        "run of the same command kept it")
    p.add_argument("--write", default=None)
    args = p.parse_args(argv)
    ref_dirs = args.reference_directions
    base = ["--resolution", str(args.resolution), "--bounces", args.bounces]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t = time.perf_counter()
        home = args.reference or tmp
        kept = (home / "reference").is_dir()
        reference = converged_reference(
            lambda out, flags: run_bake(args.scene, out, [*base, *flags]), home, ref_dirs)
        ref_seconds = time.perf_counter() - t
        judge = FlipJudge(reference, tmp / "renders")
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
                ("default without lit-surface samples (--lit-samples 0)",
                 ["--directions", str(args.directions), "--lit-samples", "0"]),
                (f"default at {2 * args.directions} directions",
                 ["--directions", str(2 * args.directions)]),
                (f"default at {4 * args.directions} directions",
                 ["--directions", str(4 * args.directions)])):
            rows.append((name, flags, run_bake(args.scene, tmp / f"v{len(rows)}",
                                               [*base, *flags])))
        scores = [judge.judge(tmp / f"v{k}", f"v{k}") for k in range(len(rows))]
        if args.before is not None:
            rows.append(("before: the same command by an earlier gi (--before)", [], None))
            scores.append(judge.judge(args.before, "before"))
        halves = FlipJudge(home / "half0", tmp / "renders-half0").judge(home / "half1", "half1")
        lines = [
            "# Benchmark: what a lightmap looks like for its time (FLIP)", "",
            f"Made by `{command_line('bench_flip.py', argv)}`: `gi-bake bake {args.scene} "
            f"--resolution {args.resolution} --bounces {args.bounces}` variants, each command "
            "timed from start to exit (without its preview), and NVIDIA's FLIP between two "
            "views of it and of the reference as gi-view renders them (the reference's camera "
            "panned ±30°, its exposure; 0: the same image). The reference: the mean of two "
            f"bakes of {ref_dirs} directions (and as many area-light samples and shadow rays) "
            "at every texel without lit-surface samples, "
            "seeds of their own (" + ("kept from an earlier run" if kept else
                                      f"{ref_seconds:.0f} s in all") +
            "). One run on this machine; compare within the table.", "",
            "| bake | s | / default's time | mean FLIP | FLIP per view | / default's FLIP |",
            "|---|---|---|---|---|---|"]
        first = (rows[0][2], scores[0]["flip_mean"])
        for (name, flags, seconds), score in zip(rows, scores):
            timed = ("", "") if seconds is None else (f"{seconds:.1f}",
                                                      f"{seconds / first[0]:.2f}")
            lines.append(f"| {name} | {timed[0]} | {timed[1]} | {score['flip_mean']:.4f} | "
                         f"{', '.join(f'{v:.4f}' for v in score['flip_views'])} | "
                         f"{score['flip_mean'] / first[1]:.2f} |")
        per_view = ", ".join(f"{v:.4f}" for v in halves["flip_views"])
        lines += ["", f"The reference's two halves against each other: FLIP "
                  f"{halves['flip_mean']:.4f} ({per_view}). Two independent noises of one size "
                  "add to √2 of one, and the mean's is 1/√2 of one, so with FLIP roughly in "
                  f"proportion the reference is about {halves['flip_mean'] / 2:.4f} from the "
                  "truth: the floor under every FLIP above."]
    publish("\n".join(lines) + "\n", args.write)


if __name__ == "__main__":
    main(sys.argv[1:])
