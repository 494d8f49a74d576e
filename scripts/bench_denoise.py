#!/usr/bin/env python
"""--denoise: the lightmap's error before and after OIDN's lightmap filter (chart by chart)
against a converged bake, and what the filter costs next to the bake it cleans, all in this
run.

    .venv/bin/python scripts/bench_denoise.py [--scene builtin:cornell] [--resolution 128]
        [--write docs/bench-denoise.md]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchlib import command_line, publish  # noqa: E402

from gi.bake import BakeSettings, bake  # noqa: E402
from gi.bake.denoise import denoise_lightmap  # noqa: E402
from gi.core.runtime import get_runtime  # noqa: E402
from gi.scene.file import load_scene  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="builtin:cornell")
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--write", default=None)
    args = ap.parse_args()
    rt = get_runtime()
    base = dict(resolution=args.resolution, bounces=3)
    ref = bake(rt, load_scene(args.scene), BakeSettings(**base, directions=2048,
                                                        light_samples=256))
    truth = ref.image(ref.irradiance)
    mask = ref.atlas.mask
    chart = ref.atlas.layout.chart[np.maximum(ref.atlas.triangle, 0)]
    denoise_lightmap(truth, mask, chart, 3)  # warm-up: OIDN's device and weights

    def error(img):
        return float(np.abs(img - truth)[mask].mean() / truth[mask].mean())

    lines = [f"# Denoising: error before and after, {args.scene}", "",
             f"`{command_line('bench_denoise.py', sys.argv[1:])}` on {rt.label}; atlas "
             f"{args.resolution}², 3 bounces, {len(np.unique(chart[mask]))} charts. Error: mean "
             "|E − E_ref| / mean E_ref over the charts' texels against a bake at 2048 "
             "directions and 256 area-light samples. Denoise time as a ratio to the bake's "
             "own passes (direct, trace, bounces) in this run.", "",
             "| directions / light samples | error before | error after | after / before "
             "| denoise × bake time |", "|---|---|---|---|---|"]
    for n, m in ((16, 4), (64, 16), (256, 64), (1024, 256)):
        r = bake(rt, load_scene(args.scene), BakeSettings(**base, directions=n,
                                                          light_samples=m))
        raw = r.image(r.irradiance, rt)
        t = time.perf_counter()
        clean = denoise_lightmap(raw, mask, chart, r.settings.padding + 1)
        t_dn = time.perf_counter() - t
        t_bake = sum(r.timings[k] for k in ("direct_s", "trace_s", "bounces_s"))
        lines.append(f"| {n} / {m} | {error(raw):.4f} | {error(clean):.4f} | "
                     f"{error(clean) / error(raw):.2f} | {t_dn / t_bake:.2f} |")
    publish("\n".join(lines) + "\n", args.write)


if __name__ == "__main__":
    main()
