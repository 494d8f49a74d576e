#!/usr/bin/env python
"""What a directional lightmap costs: `gi-bake bake` with --directional sh and monosh against
none, the whole command from start to exit, the bake's own passes (report.json) and the peak
memory of the process, on builtin:room and builtin:cornell at their defaults (no preview, the
same in every run: it does not depend on the mode). Runs are interleaved, none / sh / monosh,
so that the shared machine's noise falls on all three alike; each figure is the median.

    .venv/bin/python scripts/bench_directional.py [--repeat 3] [--write docs/bench-directional.md]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from benchlib import command_line, publish  # noqa: E402

from gi.output.folder import SH_IMAGE, BakeFolder  # noqa: E402

MODES = ("none", "sh", "monosh")
SCENES = ("builtin:room", "builtin:cornell")


def run(scene: str, mode: str, out: Path) -> tuple[float, float, float, int]:
    """(seconds start to exit, the bake's seconds from report.json, peak RSS in MiB, bytes of
    lightmap_sh.exr) of one `gi-bake bake`."""
    cmd = [sys.executable, "-m", "gi", "bake", scene, "-o", str(out), "--directional", mode,
           "--quiet", "--no-preview"]
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {err.strip()}")
    folder = BakeFolder(out)
    sh = folder.file(SH_IMAGE)
    return wall, float(folder.report()["seconds"]), usage.ru_maxrss / 1024, \
        sh.stat().st_size if sh.is_file() else 0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--write")
    args = p.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for scene in SCENES:
            run(scene, "none", Path(tmp) / "warm")  # kernel builds into the cache
            got = {m: [] for m in MODES}
            for i in range(args.repeat):
                for mode in MODES:  # a new folder each time: an up-to-date one is not baked
                    out = Path(tmp) / f"{scene.split(':')[1]}-{mode}-{i}"
                    got[mode].append(run(scene, mode, out))
                    shutil.rmtree(out)
            med = {m: np.median(np.array(v, float), axis=0) for m, v in got.items()}
            for mode in MODES:
                wall, bake_s, rss, size = med[mode]
                rows.append(f"| {scene.split(':')[1]} | {mode} | {wall:.2f} | "
                            f"{wall / med['none'][0]:.2f} | {bake_s:.2f} | "
                            f"{bake_s / med['none'][1]:.2f} | {rss:.0f} | "
                            f"{rss / med['none'][2]:.2f} | {size / 2 ** 20:.2f} |")
    head = ("# Benchmark: directional lightmaps\n\n"
            f"Made by `{command_line('bench_directional.py', sys.argv[1:])}`: "
            "`gi-bake bake SCENE --directional MODE --no-preview` at the scene's defaults, "
            f"median of {args.repeat} interleaved runs a mode; ratios against `none` in the "
            "same run. 'command': start to exit; 'bake': report.json's seconds (every pass and "
            "the outputs); 'peak RSS': the process's maximum resident memory.\n\n"
            "| scene | mode | command s | × none | bake s | × none | peak RSS MiB | × none | "
            "lightmap_sh.exr MiB |\n|---|---|---|---|---|---|---|---|---|\n")
    publish(head + "\n".join(rows) + "\n", args.write)


if __name__ == "__main__":
    main()
