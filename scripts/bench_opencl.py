#!/usr/bin/env python
"""Benchmark: the same bake on every OpenCL implementation this machine has (PoCL, and Intel's
CPU runtime where scripts/intel_opencl.sh installed it): `gi-bake bake builtin:room
--resolution 256 --directions 256 --bounces 3 --indirect-spacing 1` twice on each (the first
run builds the kernels, the second finds them in gi's binary cache), its passes, the trace's
Mrays/s, and how far each lightmap is from the first implementation's.

    bash scripts/intel_opencl.sh && . .venv/intel-opencl.env
    .venv/bin/python scripts/bench_opencl.py --write docs/bench-opencl.md
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchlib import GI_BAKE, command_line, opencl_devices, publish  # noqa: E402

from gi.core.color import LUMINANCE  # noqa: E402
from gi.output.folder import BakeFolder  # noqa: E402

BAKE = ["builtin:room", "--resolution", "256", "--directions", "256", "--bounces", "3",
        "--indirect-spacing", "1", "--no-preview", "--quiet"]
PASSES = ("atlas", "leak_guard", "direct", "trace", "bounces", "probes", "outputs")


def bake_on(device: str, folder: Path, cache: Path | None = None) -> dict:
    """One bake on `device`; `cache`: gi's kernel binary cache there (a new folder: a cold
    start that builds every kernel)."""
    env = dict(os.environ, **({"GI_CACHE_DIR": str(cache)} if cache else {}))
    t = time.perf_counter()
    subprocess.run([*GI_BAKE, "bake", *BAKE,
                    "--device", device, "-o", str(folder)], check=True, capture_output=True,
                   env=env)
    wall = time.perf_counter() - t
    rep = BakeFolder(folder).report()
    return dict(wall=wall, bake=rep["seconds"], mrays=rep["passes"]["trace"]["mrays_per_s"],
                passes={k: rep["passes"][k]["seconds"] for k in PASSES})


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write")
    args = p.parse_args()
    rows, first = [], None
    with tempfile.TemporaryDirectory() as tmp:
        # PoCL, gi's default, first: the others' ratios are to it
        for _, d in opencl_devices():
            label = f"{d.platform.name}: {d.name}"
            spec = d.platform.name.lower()
            base = Path(tmp) / str(len(rows))
            runs = [bake_on(spec, base / "cold", cache=base / "cache"),
                    bake_on(spec, base / "warm")]
            e = BakeFolder(base / "warm").image("lightmap") @ LUMINANCE
            if first is None:
                first, diff = e, None
            else:
                lit = first > 1e-3 * first.max()
                rel = np.abs(e - first)[lit] / first[lit]
                diff = (float(np.quantile(rel, 0.99)), float(rel.max()))
            rows.append(dict(label=label, cold=runs[0], warm=runs[1], diff=diff))
            print(f"{label}: {runs[1]['wall']:.1f} s warm, trace {runs[1]['mrays']:.2f} Mrays/s",
                  file=sys.stderr)
    base = rows[0]["warm"]
    lines = ["# Benchmark: one bake on each OpenCL implementation", "",
             f"Made by `{command_line('bench_opencl.py', sys.argv[1:])}`: `gi-bake bake "
             f"{' '.join(BAKE)}`, start to exit, on each OpenCL device of this machine: cold "
             "(a new kernel binary cache: every kernel built) and warm (read from gi's cache). "
             "Times in seconds; the ratios are to PoCL (gi's default) in the same run.", "",
             "| implementation | cold run | warm run | warm / PoCL's | trace Mrays/s | " +
             " | ".join(PASSES) + " | lightmap vs PoCL's: p99, max relative |",
             "|---|---|---|---|---|" + "---|" * len(PASSES) + "---|"]
    for r in rows:
        w = r["warm"]
        diff = "—" if r["diff"] is None else f"{r['diff'][0]:.1e}, {r['diff'][1]:.1e}"
        lines.append(f"| {r['label']} | {r['cold']['wall']:.1f} | {w['wall']:.1f} | "
                     f"{w['wall'] / base['wall']:.2f} | {w['mrays']:.2f} | "
                     + " | ".join(f"{w['passes'][k]:.2f}" for k in PASSES) + f" | {diff} |")
    publish("\n".join(lines) + "\n", args.write)


if __name__ == "__main__":
    main()
