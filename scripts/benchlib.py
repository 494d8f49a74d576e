"""What the benchmark scripts share: timing and the command line they print in their tables."""

from __future__ import annotations

import time

import numpy as np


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
