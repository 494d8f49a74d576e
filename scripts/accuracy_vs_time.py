#!/usr/bin/env python
"""Make docs/accuracy-vs-time.md: what accuracy costs in time, for the SH side and the bake.

SH: the irradiance of the demo's HDR sky (a sun 1e5 x the zenith) at lmax 0..8 against the
brute-force cosine integral over the map, with the projection's time; the map's resolution;
numerical (eq. 9) against analytic A_lm; the windows. Bake: sweeps of the integrating sphere,
a point-lit plane and a gradient sky's lmax against their closed forms, of the Cornell box
against a converged bake; --target-error and --time-budget bakes. Every time is from this run.

    .venv/bin/python scripts/accuracy_vs_time.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchlib import median_time  # noqa: E402

from gi.bake.settings import BakeSettings  # noqa: E402
from gi.core.color import LUMINANCE as LUM  # noqa: E402
from gi.core.fileio import write_bytes_atomic, write_text_atomic  # noqa: E402
from gi.core.runtime import get_runtime, to_device  # noqa: E402
from gi.envmap.layout import Layout, directions, solid_angles  # noqa: E402
from gi.envmap.load import sky  # noqa: E402
from gi.output.sweep import errors, pareto_png, sweep, table  # noqa: E402
from gi.scene.file import load_scene  # noqa: E402
from gi.sh.irradiance import irradiance_f64  # noqa: E402
from gi.sh.project import Projector  # noqa: E402
from gi.sh.window import fibonacci_sphere, window_weights  # noqa: E402


BAKES = [
    ("builtin:sphere-interior?albedo=0.8", BakeSettings(resolution=64),
     {"directions": [16, 64, 256, 1024], "bounces": [0, 2, 8, "auto"]}),
    ("builtin:plane-sky?light=point&intensity=100&height=2", BakeSettings(resolution=64),
     {"resolution": [32, 64, 128, 256]}),
    ("builtin:cornell", BakeSettings(resolution=128),
     {"directions": [16, 64, 256, 1024]}),
    ("builtin:room", BakeSettings(resolution=128),
     {"directions": [16, 64, 256, 1024]}),
    ("builtin:plane-sky?zenith=2&horizon=0.5", BakeSettings(resolution=32),
     {"lmax": [0, 1, 2, 4, 6, 8]}),
    ("builtin:cornell", BakeSettings(resolution=256, directions=128),  # gi.bake.sparse
     {"indirect_spacing": [1, 2, 4, 8], "light_samples": [32, 128]}),
]
TARGET_SCENE = "builtin:sphere-interior?albedo=0.5"
BUDGET_SCENE = "builtin:cornell"


def sweep_command(spec: str, base: BakeSettings, vary: dict) -> str:
    """The `gi-bake sweep` line that makes a BAKES entry: its base settings as flags."""
    default = BakeSettings()
    flags = [f"--{name} {getattr(base, name)}" for name in ("resolution", "directions")
             if getattr(base, name) != getattr(default, name)]
    return " ".join([f"gi-bake sweep '{spec}'", *flags, *(
        f"--vary {k}={','.join(map(str, v))}" for k, v in vary.items())])


def sun_sky(height: int):
    layout = Layout("equirect", height)
    return layout, sky(layout, sun_radiance=1e5, sun_cos_radius=0.9995)


def resolution_side(rt) -> str:
    """lmax 2 irradiance from maps of rising resolution against the finest map's."""
    from gi.sh.project import project_f64

    normals = fibonacci_sphere(1024)
    ref_layout, ref_env = sun_sky(512)
    ref = irradiance_f64(project_f64(ref_env.texels.astype(float), ref_layout, 2), 2,
                         normals) @ LUM
    rows = ["| map (equirect) | texels | RMS error / mean E | max error / mean E | "
            "projection ms |", "|---|---|---|---|---|"]
    for height in (16, 32, 64, 128, 256):
        layout, env = sun_sky(height)
        proj = Projector(rt, layout, 2)
        buf = to_device(rt, env.texels)
        ms = 1e3 * median_time(lambda: proj.enqueue(buf).wait(), 10)
        e = irradiance_f64(proj.project(env.texels), 2, normals) @ LUM
        rows.append(f"| {2 * height} x {height} | {layout.texel_count} | "
                    f"{np.sqrt(np.mean((e - ref) ** 2)) / ref.mean():.2e} | "
                    f"{np.abs(e - ref).max() / ref.mean():.2e} | {ms:.3f} |")
    return "\n".join(rows)


def alm_side(rt) -> str:
    """The A_lm table (M = 64, lmax 2) by eq. 9 summed over a map, against the closed form."""
    from gi.sh.irradiance import alm_table_analytic, alm_table_numeric

    exact = alm_table_analytic(rt, 64, 2)
    ms_a = 1e3 * median_time(lambda: alm_table_analytic(rt, 64, 2), 5)
    rows = ["| A_lm | summed over | max error / max A | ms | x analytic's time |",
            "|---|---|---|---|---|", f"| analytic (Â_l Y_lm) | — | 0 | {ms_a:.2f} | 1 |"]
    for n in (32, 64, 128):
        layout = Layout("paraboloid", n)
        table_ = alm_table_numeric(rt, 64, 2, layout)
        ms = 1e3 * median_time(lambda: alm_table_numeric(rt, 64, 2, layout), 3)
        rows.append(f"| numeric, eq. 9 | paraboloid 2 x {n}² | "
                    f"{np.abs(table_ - exact).max() / np.abs(exact).max():.2e} | {ms:.2f} | "
                    f"{ms / ms_a:.0f} |")
    return "\n".join(rows)


def window_side() -> str:
    """Every window at lmax 2, 4, 8 on the sun sky."""
    from gi.sh.project import project_f64

    layout, env = sun_sky(128)
    normals = fibonacci_sphere(1024)
    d, dw = directions(layout), solid_angles(layout)
    truth = ((np.maximum(normals @ d.T, 0) * dw) @ env.texels.astype(float)) @ LUM
    coeffs = project_f64(env.texels.astype(float), layout, 8)
    rows = ["| lmax | window | RMS error / mean E | min E / mean E |", "|---|---|---|---|"]
    for lmax in (2, 4, 8):
        c = coeffs[:(lmax + 1) ** 2]
        for window in ("none", "hann", "lanczos", "auto"):
            w, name = window_weights(window, lmax, c)
            e = irradiance_f64(c, lmax, normals, w) @ LUM
            rows.append(f"| {lmax} | {name} | "
                        f"{np.sqrt(np.mean((e - truth) ** 2)) / truth.mean():.4f} | "
                        f"{e.min() / truth.mean():+.4f} |")
    return "\n".join(rows)


def target_side(rt) -> tuple[str, str]:
    from gi.bake.adaptive import bake_to_target
    from gi.bake.plan import make_plan
    from gi.output.sweep import analytic_reference
    from gi.scene.builtin import load_builtin

    base = BakeSettings(resolution=64, directions=16, estimator="uniform")
    rows = ["| target | seconds | rays | rounds | directions (min..max) | estimated 95% max | "
            "estimated mean | true mean | true p95 | true max |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for target in (0.2, 0.1, 0.05, 0.03):
        scene = load_builtin(TARGET_SCENE)
        plan = make_plan(scene, base, all_effects=True)
        t = time.perf_counter()
        r = bake_to_target(rt, scene, base, target, plan)
        seconds = time.perf_counter() - t
        exact = analytic_reference(TARGET_SCENE)(r.samples.position.astype(float))
        e = errors(r.irradiance, exact, r.std_error, 0.0, r.calibration.z95)
        rel = np.abs(r.irradiance @ LUM - exact) / exact
        a = r.adaptive
        rows.append(f"| {target} | {seconds:.2f} | {sum(r.rays.values()):,} | {a['rounds']} | "
                    f"{a['directions']['min']}..{a['directions']['max']} | "
                    f"{a['estimated_error_95']['max']:.4f} | {e['est_rel_mean']:.4f} | "
                    f"{e['rel_mean']:.4f} | {np.percentile(rel, 95):.4f} | {rel.max():.4f} |")
    cmd = (f"gi-bake bake '{TARGET_SCENE}' --resolution 64 --estimator uniform "
           "--all-effects --target-error E")
    return "\n".join(rows), cmd


def budget_side(rt) -> tuple[str, str]:
    from gi.bake.adaptive import bake_in_budget
    from gi.output.sweep import converged_reference
    from gi.scene.builtin import load_builtin

    base = BakeSettings(resolution=128, directions=16)
    texel, ref, ref_std = converged_reference(rt, lambda: load_builtin(BUDGET_SCENE), base,
                                              8192, None)
    rows = ["| budget s | used s | rays | rounds | estimated mean | true mean | "
            "true p95 | inside 95% |", "|---|---|---|---|---|---|---|---|"]
    for budget in (1.0, 2.0, 4.0, 8.0):
        t = time.perf_counter()
        r = bake_in_budget(rt, load_builtin(BUDGET_SCENE), base, budget)
        used = time.perf_counter() - t
        assert np.array_equal(texel, r.samples.texel)
        e = errors(r.irradiance, ref, r.std_error, ref_std, r.calibration.z95)
        rows.append(f"| {budget:g} | {used:.2f} | {sum(r.rays.values()):,} | "
                    f"{r.adaptive['rounds']} | {e['est_rel_mean']:.4f} | {e['rel_mean']:.4f} | "
                    f"{e['rel_p95']:.4f} | {e['inside_95']:.3f} |")
    return "\n".join(rows), f"gi-bake bake {BUDGET_SCENE} --resolution 128 --time-budget S"


def sh_side(rt) -> str:
    layout = Layout("equirect", 128)
    env = sky(layout, sun_radiance=1e5, sun_cos_radius=0.9995)
    normals = fibonacci_sphere(1024)
    d, dw = directions(layout), solid_angles(layout)
    truth = (np.maximum(normals @ d.T, 0) * dw) @ env.texels.astype(float)  # brute force
    lum = LUM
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
        "has one, else against a converged bake (4096 directions and light samples, or 4x the "
        "most a sweep asks for). Errors are relative, to max(E, 1% of the mean E). "
        "`est_rel_mean`: the mean error the bake's own calibrated standard errors predict "
        "(gi.bake.calibrate); `inside_95`: how often the truth lies inside the bake's own 95% "
        "interval (E ± z95 standard errors, the reference's noise included) — 0 where the "
        "error is bias (too few bounces) rather than noise. `flip_mean`, where the reference "
        "is a bake: NVIDIA's FLIP between two views of the bake and of the reference as "
        "gi-view renders them (the reference's camera panned ±30°, its exposure for both; "
        "gi.output.perceptual): the error as the eye sees it, which counts a blotch above "
        "white noise of the same mean error (0: the same image).",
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
    parts += [
        "## The environment map's resolution (lmax 2)", "",
        "The sun sky at rising equirect resolutions against the same sky at 1024 × 512, "
        "through SH at lmax 2: a small sun needs texels finer than itself before its "
        "irradiance settles.", "", resolution_side(rt), "",
        "## Numerical A_lm (paper eq. 9) against the closed form Â_l Y_lm", "",
        "The A_lm table over a 2 × 64² normal map at lmax 2, summed over the texels of "
        "paraboloid maps of rising size (the paper's way), against the analytic table gi uses "
        "by default (`gi-bake sh --alm numeric|analytic`).", "", alm_side(rt), "",
        "## Windows", "",
        "The sun sky's irradiance against brute force with every window (`--window`); "
        "`auto` is the mildest Hann window that keeps E >= 0 everywhere.", "",
        window_side(), "",
    ]
    images = ROOT / "docs" / "images"
    work = Path(tempfile.mkdtemp(prefix="gi-accuracy-"))  # FLIP's bake folders and renders
    for n, (spec, base, vary) in enumerate(BAKES):
        t = time.perf_counter()
        rows, reference = sweep(rt, spec, lambda s=spec: load_scene(s), base, vary,
                                flip_dir=work / f"sweep-{n}")
        print(f"{spec}: {time.perf_counter() - t:.1f} s", file=sys.stderr)
        png = images / f"pareto-{n}.png"
        write_bytes_atomic(png, pareto_png(rows, spec, reference))
        parts += [f"## `{spec}` (reference: {reference})", "",
                  f"`{sweep_command(spec, base, vary)}`", "",
                  table(rows), "", f"![Pareto plot](images/{png.name})", ""]
    rows, cmd = target_side(rt)
    parts += ["## --target-error (adaptive directions)", "",
              f"`{cmd}` (the eq. 11 estimator, so that the integrating sphere has noise to "
              "refine). Rounds refine every texel whose calibrated 95% error is above the "
              "target; `estimated mean` is the mean error the result's standard errors "
              "predict, recalibrated at the end by replaying each pilot texel's rounds.", "",
              rows, ""]
    rows, cmd = budget_side(rt)
    parts += ["## --time-budget (progressive)", "",
              f"`{cmd}`: refine the worse half of the texels while the next round's "
              "predicted time fits. True errors against a converged bake (relative, floored at "
              "1% of the mean as the estimate is).", "", rows, ""]
    parts += flip_section()
    parts += visibility_section()
    write_text_atomic(ROOT / "docs" / "accuracy-vs-time.md", "\n".join(parts))


def flip_section() -> list[str]:
    """FLIP against time at the room's defaults, as scripts/bench_flip.py last wrote it
    (docs/bench-flip.md: its converged reference takes ~4 minutes): its table and floor."""
    lines = (ROOT / "docs" / "bench-flip.md").read_text().splitlines()
    end = next(k for k, line in enumerate(lines) if line.startswith("The reference's two"))
    return ["## What a lightmap looks like for its time (FLIP)", "",
            "Before issue 30 and after, at more directions, denoised, dense: what the eye sees "
            "for the time. The renders side by side and what the numbers say: "
            "[bench-flip.md](bench-flip.md). From it:", "", *lines[2:end + 1], ""]


def visibility_section() -> list[str]:
    """The shadow-map and depth-separation table, as scripts/bench_methods.py last wrote it
    (docs/bench-methods.md; that run takes ~10 minutes, so it is not repeated here)."""
    table = (ROOT / "docs" / "bench-methods.md").read_text().splitlines()
    return ["## Visibility and shadow methods", "",
            "The paper's depth-buffer shadow map (§6.2, `--shadows map`) and depth separation "
            "(§6.3, `--visibility peel`) beside rays; what each does and why it errs: "
            "[methods.md](methods.md). From [bench-methods.md](bench-methods.md):", "",
            *table[2:], ""]


if __name__ == "__main__":
    main()
