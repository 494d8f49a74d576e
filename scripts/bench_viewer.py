#!/usr/bin/env python
"""Benchmark: gi-view frames per second at 640 x 480 on `builtin:room` with the vase lit by SH
(the paper's §5.3 setting: 18 frames/s on a GeForce 6800), headless (EGL).

The bake runs in this process (PoCL); the frames are timed in a child process, since Mesa's
software renderer and PoCL each bring an LLVM. Frames per second = (N - 1) / (time of N frames
- time of 1 frame), so context creation and uploads are left out.

    .venv/bin/python scripts/bench_viewer.py --write docs/bench-viewer.md
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchlib import command_line, publish  # noqa: E402

CHILD = """
import json, sys, time
from gi.viewer.main import render_offscreen
folder, frames = sys.argv[1], int(sys.argv[2])
out = {}
for n in (1, frames):
    t = time.perf_counter()
    render_offscreen(folder, (640, 480), frames=n)
    out[n] = time.perf_counter() - t
import moderngl
ctx = moderngl.create_standalone_context(backend="egl")
renderer = ctx.info["GL_RENDERER"]
ctx.release()
print(json.dumps({"one": out[1], "many": out[frames], "frames": frames, "renderer": renderer}))
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--folder", help="an existing bake of builtin:room (default: bake one)")
    p.add_argument("--write")
    args = p.parse_args()
    folder = args.folder
    if folder is None:
        folder = tempfile.mkdtemp(prefix="gi-bench-viewer-")
        r = subprocess.run([sys.executable, "-m", "gi", "bake", "builtin:room", "-o", folder,
                            "--resolution", "256", "--directions", "64", "--quiet"],
                           capture_output=True, text=True)
        if r.returncode:
            sys.exit(r.stderr)
    repo = str(Path(__file__).resolve().parents[1])
    r = subprocess.run([sys.executable, "-c", CHILD, folder, str(args.frames)],
                       capture_output=True, text=True, cwd=repo)
    if r.returncode:
        sys.exit(r.stderr)
    t = json.loads(r.stdout.strip().splitlines()[-1])
    fps = (t["frames"] - 1) / max(t["many"] - t["one"], 1e-9)
    text = "\n".join([
        "# Benchmark: viewer frame rate",
        "",
        f"Made by `{command_line('bench_viewer.py', sys.argv[1:])}`: `builtin:room` (5,468 "
        "lightmapped triangles) and the 2,496-triangle vase lit by the probe grid through the "
        f"A_lm texture, 640 × 480, headless EGL on {t['renderer']}.",
        "",
        "| frames | seconds | frames/s |",
        "|---|---|---|",
        f"| {t['frames']} (after the first) | {t['many'] - t['one']:.3f} | {fps:.0f} |",
        "",
        "The paper's §5.3: a little under 18 frames/s on a GeForce 6800 (a GPU); this is Mesa's "
        "software rasteriser on 2 CPU cores.",
        "",
    ])
    publish(text, args.write)


if __name__ == "__main__":
    main()
