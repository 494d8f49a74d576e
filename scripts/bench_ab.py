#!/usr/bin/env python
"""Benchmark: the whole `gi-bake bake` command of two source trees, in turn, on one machine:
what a change did to the time a user waits, measured as this shared, noisy machine allows
(a ratio of two moments would carry its load; rounds in turn do not).

    git worktree add /tmp/gi-before HEAD~1
    .venv/bin/python scripts/bench_ab.py /tmp/gi-before . --rounds 5 -- builtin:room \\
        --resolution 512 --directions 256 --bounces 3 --no-preview

Each tree runs as `python -m gi bake ARGS -o DIR --quiet` with its own sources first on the
path (the kernels of its own `kernels/`, through a `gi/kernels` link made for the runs where
it has none), and its own user-level stage cache (the code's hash keys its entries, so two trees
sharing one would evict each other's large ones) beside the shared kernel binaries and
tables. The first round fills those caches and is left out where there are more than two.
Prints each run's wall time and passes (report.json), then each tree's best and median.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gi.core.runtime import cache_root  # noqa: E402
from gi.output.folder import BakeFolder  # noqa: E402


def prepared(tree: Path, cache: Path, made: list[Path]) -> dict:
    """The environment that runs `tree`'s gi with `cache` as its user-level cache; a
    `gi/kernels` link made for it goes into `made` (removed when the runs end)."""
    link = tree / "gi" / "kernels"
    if not link.exists():  # a source checkout's kernels live beside gi/, as the wheel maps them
        link.symlink_to(tree / "kernels")
        made.append(link)
    cache.mkdir(parents=True, exist_ok=True)
    for part in ("kernels", "tables"):
        (cache_root() / part).mkdir(parents=True, exist_ok=True)
        if not (cache / part).exists():
            (cache / part).symlink_to(cache_root() / part)
    return dict(os.environ, PYTHONPATH=str(tree), GI_CACHE_DIR=str(cache))


def run_once(tree: Path, env: dict, args: list[str], out: Path) -> tuple[float, dict]:
    shutil.rmtree(out, ignore_errors=True)  # a current bake folder would make it a no-op
    cmd = [sys.executable, "-m", "gi", "bake", *args, "-o", str(out), "--quiet"]
    t = time.perf_counter()
    subprocess.run(cmd, cwd=tree, env=env, check=True, capture_output=True)
    wall = time.perf_counter() - t
    passes = BakeFolder(out).report()["passes"]
    return wall, {k: round(v["seconds"], 2) for k, v in passes.items() if v["seconds"] >= 0.01}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                usage="%(prog)s BEFORE AFTER [--rounds N] -- BAKE ARGS")
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path)
    p.add_argument("--rounds", type=int, default=5)
    argv = sys.argv[1:]
    if "--" not in argv:
        p.error("give gi-bake bake's arguments after --")
    split = argv.index("--")
    a, args = p.parse_args(argv[:split]), argv[split + 1:]
    trees = {"before": a.before.resolve(), "after": a.after.resolve()}
    walls: dict[str, list[float]] = {k: [] for k in trees}
    made: list[Path] = []
    with tempfile.TemporaryDirectory(prefix="gi-ab-") as tmp:
        try:
            envs = {k: prepared(t, Path(tmp) / f"cache-{k}", made) for k, t in trees.items()}
            for r in range(a.rounds):
                for name, tree in trees.items():
                    wall, passes = run_once(tree, envs[name], args, Path(tmp) / f"bake-{name}")
                    walls[name].append(wall)
                    print(f"round {r + 1} {name:6s} {wall:6.2f} s  {passes}", flush=True)
        finally:
            for link in made:
                link.unlink()
    skip = 1 if a.rounds > 2 else 0
    for name, w in walls.items():
        kept = w[skip:]
        print(f"{name:6s} best {min(kept):.2f} s, median {statistics.median(kept):.2f} s "
              f"over {len(kept)} rounds")


if __name__ == "__main__":
    main()
