#!/usr/bin/env python
"""Benchmark: gather points chosen by the indirect light, not by geometry alone (issue 30).

Would the sparse gather (gi.bake.sparse) look better for its rays if it added gather points
where its blend is biased, rather than only where the geometry says indirect light may change?
Emulated on one bake with every texel gathered, so that every candidate point's gather exists
and has the noise a sparse bake's would (the same directions): a blend of those gathers at
the geometry's points (the default lattice), at twice as dense a lattice everywhere, and at
the geometry's points plus, in each cell whose blend's squared bias (the leave-out estimate
of gi.bake.sparse.interpolation_bias, from this very gather) exceeds a share of its noise
(the blend's variance), the next finer lattice's points (`interpolation`'s `cap`). Each
blend with the shrinkage and surpluses of a bake; the direct light the bake's own. FLIP of
two views against the reference of scripts/bench_flip.py (1024 directions at every texel,
another seed); more directions' gain for comparison from docs/bench-flip.md.

    python scripts/bench_point_choice.py [--seeds 11,12] [--write PATH]
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_flip import run_bake  # noqa: E402
from benchlib import command_line, publish  # noqa: E402

from gi.bake.pipeline import bake, geometry_stage, with_lightmaps  # noqa: E402
from gi.bake.surveys import survey_stage  # noqa: E402
from gi.bake.settings import BakeSettings  # noqa: E402
from gi.bake.smoothing import point_smoothing  # noqa: E402
from gi.bake.sparse import (Interpolation, atlas_interpolation,  # noqa: E402
                            atlas_interpolation_bias, interpolation, texel_charts)
from gi.bake.surplus import level_surplus  # noqa: E402
from gi.core.runtime import get_runtime  # noqa: E402
from gi.output.perceptual import FlipJudge  # noqa: E402
from gi.output.write import write_bake_outputs  # noqa: E402
from gi.scene.file import load_scene  # noqa: E402

SCENE, RESOLUTION, DIRECTIONS, BOUNCES, SPACING = "builtin:room", 512, 256, 3, 4
SHARES = (1.0, 0.25)  # refine where bias^2 > share x noise


def blends(rt, seed: int):
    """(the dense bake, [(name, Interpolation)]) for one seed."""
    scene = load_scene(SCENE)
    dense = bake(rt, scene, BakeSettings(resolution=RESOLUTION, directions=DIRECTIONS,
                                         bounces=BOUNCES, indirect_spacing=1, seed=seed))
    _, harmonic, _ = survey_stage(rt, geometry_stage(rt, scene, dense.atlas), seed, True)
    a, s = dense.atlas, dense.samples
    geometry = (a.mask.shape, s.texel, texel_charts(a, s), s.position, s.normal, harmonic)

    def whole(interp: Interpolation) -> Interpolation:
        interp = dataclasses.replace(interp, surplus=level_surplus(
            interp.points, interp.level, *geometry, SPACING))
        smooth, pool = point_smoothing(interp.points, *geometry, SPACING)
        return dataclasses.replace(interp, smooth=smooth, pool=pool)

    base = atlas_interpolation(a, s, harmonic, SPACING)
    gather = (dense.irradiance - dense.lights).astype(np.float64)
    var = dense.var_gather.astype(np.float64)
    bias2 = atlas_interpolation_bias(base, a, s, harmonic, gather[base.points],
                                     var[base.points])
    noise = base.expand_variance(var[base.points])
    out = [(f"the geometry's points (spacing {SPACING}, the default)", base),
           (f"spacing {SPACING // 2} everywhere", atlas_interpolation(a, s, harmonic,
                                                                      SPACING // 2))]
    for share in SHARES:
        refine = (bias2 > share * noise) & (base.level > 1)
        cap = np.where(refine, base.level // 2, SPACING)
        out.append((f"and finer where bias² > {share:g} x noise ({refine.mean():.1%} of "
                    "texels)", whole(interpolation(*geometry, SPACING, cap=cap))))
    return dense, gather, var, out


def judged(rt, judge: FlipJudge, dense, gather, var, interp: Interpolation, work: Path) -> float:
    """FLIP of the dense bake's lights plus `interp`'s blend of its gathers (shrunk)."""
    points = gather[interp.points].astype(np.float32)
    change, _, _ = interp.shrink(points, var[interp.points], dense.calibration.gather)
    r = copy.copy(dense)
    r.irradiance = (dense.lights + interp.expand(points) + change).astype(np.float32)
    r.lightmaps = None
    with_lightmaps(r, dict(dense.timings))
    write_bake_outputs(rt, r, work, {}, None, preview=False)
    return judge.judge(work, work.name)["flip_mean"]


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="11,12")
    p.add_argument("--write", default=None)
    args = p.parse_args(argv)
    seeds = [int(v) for v in args.seeds.split(",")]
    rt = get_runtime(None)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run_bake(SCENE, tmp / "reference", ["--resolution", str(RESOLUTION), "--bounces",
                                            str(BOUNCES), "--directions", str(4 * DIRECTIONS),
                                            "--indirect-spacing", "1", "--seed", "1001"])
        judge = FlipJudge(tmp / "reference", tmp / "renders")
        rows: dict[str, list[tuple[int, float]]] = {}
        for seed in seeds:
            dense, gather, var, found = blends(rt, seed)
            for k, (name, interp) in enumerate(found):
                flip = judged(rt, judge, dense, gather, var, interp, tmp / f"s{seed}_{k}")
                rows.setdefault(name.split(" (")[0] if k > 1 else name, []).append(
                    (len(interp.points), flip))
                print(f"seed {seed}: {name}: {len(interp.points)} points, FLIP {flip:.4f}",
                      file=sys.stderr)
    first = next(iter(rows.values()))
    lines = [
        "| blend | gather points | / default's | mean FLIP | / default's FLIP |",
        "|---|---|---|---|---|"]
    for name, got in rows.items():
        n, f = np.mean([g[0] for g in got]), np.mean([g[1] for g in got])
        n0, f0 = np.mean([g[0] for g in first]), np.mean([g[1] for g in first])
        lines.append(f"| {name} | {n:,.0f} | {n / n0:.2f} | {f:.4f} | {f / f0:.3f} |")
    text = "\n".join([
        f"Made by `{command_line('bench_point_choice.py', argv)}`: {SCENE} {RESOLUTION}², "
        f"{DIRECTIONS} directions, {BOUNCES} bounces, every blend from one bake with every "
        f"texel gathered (seeds {args.seeds}, means over them).", "", *lines]) + "\n"
    publish(text, args.write)


if __name__ == "__main__":
    main(sys.argv[1:])
