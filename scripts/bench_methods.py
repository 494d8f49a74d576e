#!/usr/bin/env python
"""The paper's methods beside ours: error against time for --shadows rays/map and
--visibility rays/peel, on the Cornell box (with a sun through its open front, so a shadow
map has something to do) and the room, against a converged ray-traced bake of each.

Time is the bake's passes (shadow map, direct light, leak guard, trace or peel, bounces),
not the atlas or BVH they share, as a ratio to the first row of the scene measured in the
same run (rays/rays at 256 directions); error is the mean |E - E_ref| / mean E_ref
(luminance) over all texels, and for shadow rows also of the direct light alone.

    .venv/bin/python scripts/bench_methods.py [--resolution 128] [--write docs/bench-methods.md]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchlib import command_line, publish  # noqa: E402

from gi.bake import BakeSettings, bake
from gi.core.color import LUMINANCE  # noqa: E402
from gi.core.runtime import get_runtime  # noqa: E402
from gi.scene.file import load_scene  # noqa: E402

PASSES = ("shadow_map_s", "direct_s", "leak_guard_s", "trace_s", "bounces_s")
CORNELL_SUN = ('scene = "builtin:cornell"\n[sun]\nelevation = 30\nazimuth = 180\n'
               'irradiance = 20\n')


def passes_time(r) -> float:
    return sum(r.timings.get(k, 0.0) for k in PASSES)


def error(e, ref) -> float:
    a, b = e @ LUMINANCE, ref @ LUMINANCE
    return float(np.abs(a - b).mean() / b.mean())


def rows_for(rt, spec: str, res: int, repeat: int) -> list[tuple]:
    base = dict(resolution=res, bounces=3, light_samples=16)
    ref = bake(rt, load_scene(spec), BakeSettings(**{**base, "light_samples": 256},
                                                  directions=4096))
    configs = [("rays", "rays", 256, {})]
    configs += [("map", "rays", 256, {"shadow_map_resolution": m}) for m in (512, 1024, 2048,
                                                                             4096)]
    configs += [("rays", "rays", n, {}) for n in (64, 1024)]
    configs += [("rays", "peel", n, {"peel_resolution": 256}) for n in (64, 256, 1024)]
    configs += [("rays", "peel", 256, {"peel_resolution": p}) for p in (128, 512)]
    out, t0 = [], None
    for shadows, vis, n, extra in configs:
        settings = BakeSettings(**base, directions=n, shadows=shadows, visibility=vis, **extra)
        bake(rt, load_scene(spec), settings)  # warm-up: kernels compiled, caches hot
        times, r = [], None
        for _ in range(repeat):
            r = bake(rt, load_scene(spec), settings)
            times.append(passes_time(r))
        t = float(np.median(times))
        t0 = t0 or t
        detail = (f"map {extra['shadow_map_resolution']}²" if shadows == "map" else
                  f"{extra['peel_resolution']}² layers" if vis == "peel" else "")
        if r.peel_overflow:
            detail += f", {r.peel_overflow} dropped"
        out.append((shadows, vis, n, detail, t, t / t0, error(r.irradiance, ref.irradiance),
                    error(r.no_bounce, ref.no_bounce)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--write", default=None)
    args = ap.parse_args()
    rt = get_runtime()
    with tempfile.TemporaryDirectory() as tmp:
        cornell = Path(tmp) / "cornell-sun.toml"
        cornell.write_text(CORNELL_SUN)
        scenes = [("cornell + sun", str(cornell)), ("room", "builtin:room")]
        lines = [
            "# The paper's shadow map and depth separation beside rays: error against time",
            "",
            f"`{command_line('bench_methods.py', sys.argv[1:])}` on {rt.label}; atlas "
            f"{args.resolution}², 3 bounces, 16 area-light samples. Time: the bake's passes "
            "(shadow map, direct, leak guard, trace or peel, bounces), median of "
            f"{args.repeat}, as a ratio to the scene's first row measured in the same run. "
            "Error: mean |E − E_ref| / mean E_ref (luminance) against a ray-traced bake at "
            "4096 directions and 256 area-light samples; `direct`: the same for the direct "
            "light alone (where the shadow method acts).",
            "",
            "| scene | shadows | visibility | directions | resolution | passes s | × time "
            "| error E | error direct |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for name, spec in scenes:
            for row in rows_for(rt, spec, args.resolution, args.repeat):
                shadows, vis, n, detail, t, ratio, err, err_d = row
                lines.append(f"| {name} | {shadows} | {vis} | {n} | {detail or '—'} | "
                             f"{t:.3f} | {ratio:.2f} | {err:.4f} | {err_d:.4f} |")
    publish("\n".join(lines) + "\n", args.write)


if __name__ == "__main__":
    main()
