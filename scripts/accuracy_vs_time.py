#!/usr/bin/env python
"""Make docs/accuracy-vs-time.md: what accuracy costs in time, for the SH side and the bake.

SH: the irradiance of the demo's HDR sky (a sun 1e5 x the zenith) at lmax 0..8 against the
brute-force cosine integral over the map, with the projection's time. Bake: sweeps of the
integrating sphere and a point-lit plane against their closed forms, and of the Cornell box
against a converged bake. Every time is from this run.

    .venv/bin/python scripts/accuracy_vs_time.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchlib import median_time  # noqa: E402
from gi.bake import BakeSettings  # noqa: E402
from gi.envmap import sky  # noqa: E402
from gi.envmap_layout import Layout, directions, solid_angles  # noqa: E402
from gi.fileio import write_bytes_atomic, write_text_atomic  # noqa: E402
from gi.runtime import get_runtime, to_device  # noqa: E402
from gi.scene_file import load_scene  # noqa: E402
from gi.sh_irradiance import irradiance_f64  # noqa: E402
from gi.sh_project import Projector  # noqa: E402
from gi.sh_window import fibonacci_sphere, window_weights  # noqa: E402
from gi.sweep import pareto_png, sweep, table  # noqa: E402

BAKES = [
    ("builtin:sphere-interior?albedo=0.8", BakeSettings(resolution=64, light_samples=16),
     {"directions": [16, 64, 256], "bounces": [0, 2, 8, "auto"]}),
    ("builtin:plane-sky?light=point&intensity=100&height=2", BakeSettings(resolution=64),
     {"resolution": [32, 64, 128, 256]}),
    ("builtin:cornell", BakeSettings(resolution=128, bounces=3),
     {"directions": [16, 64, 256]}),
]


def sh_side(rt) -> str:
    layout = Layout("equirect", 128)
    env = sky(layout, sun_radiance=1e5, sun_cos_radius=0.9995)
    normals = fibonacci_sphere(1024)
    d, dw = directions(layout), solid_angles(layout)
    truth = (np.maximum(normals @ d.T, 0) * dw) @ env.texels.astype(float)  # brute force
    lum = np.array([0.2126, 0.7152, 0.0722])
    t_lum = truth @ lum
    rows = ["| lmax | window | RMS error / mean E | max error / mean E | min E / mean E | "
            "projection ms |", "|---|---|---|---|---|---|"]
    for lmax in range(9):
        proj = Projector(rt, layout, lmax)
        buf = to_device(rt, env.texels)
        ms = 1e3 * median_time(lambda: proj.enqueue(buf).wait(), 10)
        coeffs = proj.project(env.texels)
        for window in ("none", "auto"):
            w, name = window_weights(window, lmax, coeffs)
            e = irradiance_f64(coeffs, lmax, normals, w) @ lum
            mean = t_lum.mean()
            rows.append(f"| {lmax} | {name} | {np.sqrt(np.mean((e - t_lum) ** 2)) / mean:.4f} | "
                        f"{np.abs(e - t_lum).max() / mean:.4f} | {e.min() / mean:+.4f} | "
                        f"{ms:.3f} |")
    return "\n".join(rows)


def main() -> None:
    rt = get_runtime()
    parts = [
        "# Accuracy against time",
        "",
        "Made by `python scripts/accuracy_vs_time.py` on " + rt.label + ". Every time is from "
        "the same run on this 2-core machine; errors are against closed forms where a scene "
        "has one, else against a converged bake. `inside_95`: how often the truth lies inside "
        "the bake's own 95% interval (E ± 1.96 standard errors) — 0 where the error is bias "
        "(too few bounces) rather than noise.",
        "",
        "## SH irradiance of an HDR sky (a sun 10⁵ × the zenith)",
        "",
        "Against the brute-force cosine integral over the 256 × 128 map, at 1024 normals, "
        "relative to the mean irradiance (relative errors per normal are meaningless on the "
        "side facing away from the sun, where E is nearly 0); `min E` below 0 is ringing, "
        "which the `auto` window removes at the cost of blur. The projection's time is the "
        "device reduction alone.",
        "",
        sh_side(rt),
        "",
    ]
    images = ROOT / "docs" / "images"
    for n, (spec, base, vary) in enumerate(BAKES):
        t = time.perf_counter()
        rows, reference = sweep(rt, spec, lambda s=spec: load_scene(s), base, vary)
        print(f"{spec}: {time.perf_counter() - t:.1f} s", file=sys.stderr)
        png = images / f"pareto-{n}.png"
        write_bytes_atomic(png, pareto_png(rows, spec, reference))
        parts += [f"## `{spec}` (reference: {reference})", "",
                  f"`gi-bake sweep '{spec}' " + " ".join(
                      f"--vary {k}={','.join(map(str, v))}" for k, v in vary.items()) + "`", "",
                  table(rows), "", f"![Pareto plot](images/{png.name})", ""]
    write_text_atomic(ROOT / "docs" / "accuracy-vs-time.md", "\n".join(parts))


if __name__ == "__main__":
    main()
