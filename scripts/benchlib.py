"""What the benchmark scripts share: timing, the command line they print in their tables, how
they run gi-bake in a child process and the order they take OpenCL devices in."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np


# `gi-bake` as a child process of this Python (the checkout's gi, venv or not)
GI_BAKE = [sys.executable, "-c", "import gi_entry; gi_entry.bake()"]


def opencl_devices() -> list[tuple[int, object]]:
    """(gi's device index, device) of every OpenCL device, PoCL (gi's default) first."""
    from gi.core.runtime import list_devices

    return sorted(enumerate(list_devices()),
                  key=lambda d: "portable" not in d[1].platform.name.lower())


def median_time(fn, repeat: int) -> float:
    """Median seconds of `fn()` over `repeat` calls, after one warm-up call."""
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def command_line(script: str, argv: list[str]) -> str:
    """`python scripts/NAME.py ARGS` without `--write FILE` (the table's own file)."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a == "--write":
            skip = True
        elif not a.startswith("--write="):
            out.append(a)
    return " ".join([f"python scripts/{script}", *out])


def publish(text: str, path: str | None) -> None:
    """Print a benchmark's table, and write it to `path` (atomically) when one is given."""
    print(text)
    if path:
        from gi.core.fileio import write_text_atomic

        write_text_atomic(path, text)


REFERENCE_SEEDS = (1001, 2002)
# each half's directions: two such halves are FLIP 0.014 apart on builtin:room 512^2
REFERENCE_DIRECTIONS = 4096


def converged_reference(bake: Callable[[Path, list[str]], object], folder: Path,
                        directions: int) -> Path:
    """`folder`/reference: the mean (gi.output.perceptual.mean_bake) of two bakes by
    `bake(out, flags)` at `directions` (and as many area-light samples, and shadow rays over
    each texel and the sun's disc) at every texel, seeds REFERENCE_SEEDS, by the directions
    alone (no lit-surface samples: a reference independent of them), in `folder`/half0 and
    half1. 32 shadow rays (the default then) left both halves' sun edges a few percent
    apart, which every bake judged against them would read as its own error. One bake of 4x
    a default's directions is not converged: two of them are FLIP 0.025 apart on
    builtin:room 512² (docs/bench-flip.md).
    Where `folder` already holds one (kept by an earlier run of the same command), it is
    taken as it is."""
    from gi.bake.settings import BakeSettings
    from gi.output.perceptual import mean_bake
    from gi.output.sweep import converged_settings

    if (folder / "reference").is_dir():
        return folder / "reference"
    strong = converged_settings(BakeSettings(), directions)  # the sweep's sample counts
    halves = [folder / f"half{k}" for k in range(len(REFERENCE_SEEDS))]
    for half, seed in zip(halves, REFERENCE_SEEDS):
        bake(half, ["--directions", str(directions), "--light-samples", str(strong.light_samples),
                    "--shadow-samples", str(strong.shadow_samples),
                    "--indirect-spacing", "1", "--lit-samples", "0", "--seed", str(seed)])
    return mean_bake(halves, folder / "reference")
