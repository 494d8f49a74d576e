"""What accuracy costs in time: bake a scene over a grid of settings and measure each against a
reference (the closed form where the built-in scene has one, else a converged bake).

    gi-bake sweep builtin:sphere-interior --vary directions=16,64,256 --vary bounces=0,2,auto

For every setting: the bake's time and rays, and the error of E per texel against the
reference: RMSE (luminance), mean and 95th-percentile relative error, the maximum, and how
often the reference lies inside the bake's own 95% interval (E ± 1.96 standard errors); and,
where the reference is a bake (converged, or a folder), `flip_mean`: FLIP between views of the
two as gi-view renders them (gi.output.perceptual), the error as the eye sees it.
Written as sweep.csv, sweep.json and pareto.png (error against time, log-log).
"""

from __future__ import annotations

import csv
import io
import itertools
import time
from dataclasses import replace
from pathlib import Path
from urllib.parse import parse_qsl

import numpy as np

from gi.bake.calibrate import FLOOR, Z_NORMAL
from gi.bake.cache import bake_key
from gi.bake.pipeline import bake
from gi.bake.plan import make_plan
from gi.bake.settings import MAX_DIRECTIONS, MAX_SHADOW_SAMPLES, BakeSettings
from gi.core.color import LUMINANCE
from gi.core.errors import GiError, SettingError
from gi.core.fileio import write_bytes_atomic, write_json_atomic, write_text_atomic
from gi.output.folder import BakeFolder
from gi.output.perceptual import FlipJudge
from gi.output.write import write_bake_outputs
from gi.scene.model import Scene

VARY_KEYS = {"directions": int, "bounces": str, "resolution": int, "light_samples": int,
             "lmax": int, "shadows": str, "visibility": str, "shadow_map_resolution": int,
             "peel_resolution": int, "indirect_spacing": str}
SETTING_NAME = {"lmax": "env_lmax"}  # --vary name -> BakeSettings field


def parse_vary(items: list[str]) -> dict[str, list]:
    """['directions=16,64', 'bounces=0,auto'] ->
    {'directions': [16, 64], 'bounces': [0, 'auto']}"""
    out: dict[str, list] = {}
    for item in items:
        key, _, values = item.partition("=")
        key = key.strip().replace("-", "_")
        if key not in VARY_KEYS or not values:
            raise SettingError("vary", item, "use NAME=V1,V2,... with NAME one of "
                          f"{', '.join(VARY_KEYS)}")
        parsed = []
        for v in values.split(","):
            v = v.strip()
            if key in ("bounces", "indirect_spacing"):  # a number or auto
                parsed.append(v if v == "auto" else _int(v, item))
            elif VARY_KEYS[key] is str:  # a method name: BakeSettings.check refuses others
                parsed.append(v)
            else:
                parsed.append(_int(v, item))
        out[key] = parsed
    return out


def _int(text: str, item: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise SettingError("vary", item, f"{text!r} is not a whole number") from None


def analytic_reference(spec: str):
    """E(position) of a built-in scene that has a closed form, or None."""
    if not spec.startswith("builtin:"):
        return None
    name, _, query = spec[len("builtin:"):].partition("?")
    q = {k: v for k, v in parse_qsl(query)}

    def num(key, default):
        return float(q.get(key, default))

    if name == "sphere-interior":
        rho, le = num("albedo", 0.5), num("emission", 1.0)
        return lambda p: np.full(len(p), np.pi * le / (1 - rho))  # E = pi (L - Le) / rho
    if name == "furnace":
        return lambda p: np.full(len(p), np.pi * num("radiance", 1.0))
    if name == "plane-sky":
        light = q.get("light", "sky")
        if light == "sky":  # E = 2 pi int_0^1 (h (1 - mu) + z mu) mu dmu = pi (h + 2 z) / 3
            z, h = (num(k, -1.0) for k in ("zenith", "horizon"))
            z, h = (v if v >= 0 else num("radiance", 1.0) for v in (z, h))
            return lambda p: np.full(len(p), np.pi * (h + 2 * z) / 3)
        if light == "sun":
            return lambda p: np.full(len(p), num("irradiance", 1.0) *
                                     np.sin(np.radians(num("elevation", 60.0))))
        if light == "point":
            i, h = num("intensity", 100.0), num("height", 2.0)
            return lambda p: i * h / (h * h + p[:, 0] ** 2 + p[:, 2] ** 2) ** 1.5
    return None


MEAN_ABS_NORMAL = np.sqrt(2 / np.pi)  # E|X| / sigma for a normal error


def errors(e: np.ndarray, ref: np.ndarray, std: np.ndarray, ref_std=0.0,
           z95: float = Z_NORMAL) -> dict:
    """The bake's error against `ref` (luminance; relative to max(|ref|, FLOOR x mean), as
    gi.bake.adaptive judges it), and its own estimate: `est_rel_mean` is the mean relative
    error its standard errors predict, `inside_95` how often the truth lies in its 95%
    interval E +- z95 sigma (sigma: the bake's and the reference's standard errors together)."""
    lum = e @ LUMINANCE if e.ndim == 2 else e
    diff = lum - ref
    scale = np.maximum(np.abs(ref), FLOOR * max(float(np.abs(ref).mean()), 1e-30))
    rel = np.abs(diff) / scale
    sigma = np.sqrt(np.asarray(std, float) ** 2 + np.asarray(ref_std, float) ** 2)
    return {"rmse": float(np.sqrt(np.mean(diff ** 2))), "rel_mean": float(rel.mean()),
            "rel_p95": float(np.percentile(rel, 95)), "rel_max": float(rel.max()),
            "est_rel_mean": float(np.mean(MEAN_ABS_NORMAL * np.asarray(std) / scale)),
            "inside_95": float(np.mean(np.abs(diff) <= z95 * sigma + 1e-6 * np.abs(ref)))}


def reference_from_folder(path: Path, texel: np.ndarray) -> np.ndarray:
    """E (luminance) at `texel` from an earlier bake's lightmap (same atlas required)."""
    folder = BakeFolder(path)
    try:
        ref_texel = folder.texels().texel
        lightmap = folder.image("lightmap")
    except GiError as err:
        raise SettingError("reference", str(path), f"not a usable bake folder ({err})") from None
    if not np.array_equal(ref_texel, texel):
        raise SettingError("reference", str(path), "baked on another atlas; use the same scene "
                           "and BakeSettings.resolution")
    return lightmap.reshape(-1, lightmap.shape[-1])[texel, :3] @ LUMINANCE


REFERENCE_DIRECTIONS = 4096  # at least, and 4x the most a sweep asks for


def converged_settings(settings: BakeSettings, directions: int) -> BakeSettings:
    """`directions` (and as many light samples, or 4x the sweep's), bounces to convergence, a
    different seed (so its noise is independent of the bakes it judges), every texel gathered
    (no blend's bias in the reference), and as many shadow rays over each texel and the sun's
    disc (at most MAX_SHADOW_SAMPLES; 32 left a sun's edge texels a few percent off, the
    default 128 about 1%). One shadow ray (a hard, point-sampled edge) stays one: it is another
    estimand."""
    ls = directions if settings.light_samples is None else \
        max(4 * settings.light_samples, directions)
    shadow = settings.shadow_samples if settings.shadow_samples == 1 else \
        min(MAX_SHADOW_SAMPLES, max(4 * settings.shadow_samples, directions))
    return replace(settings, directions=directions, bounces="auto", light_samples=ls,
                   shadow_samples=shadow,
                   seed=settings.seed + 1000, tolerance=min(settings.tolerance, 1e-5),
                   indirect_spacing=1)


def converged_reference(rt, load, settings: BakeSettings, directions: int, cache,
                        folder: Path | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(texel, E luminance, its standard error) of a converged bake, kept in `cache` under its
    settings' key; `folder`: also written there as a bake folder (kept while current), for
    the views FLIP compares."""
    strong = converged_settings(settings, directions)
    scene = load()
    plan = make_plan(scene, strong, all_effects=True)  # the reference takes no shortcut
    key = bake_key(scene, strong, plan)
    stage = f"reference-r{settings.resolution}-d{settings.texel_density}"
    hit = cache.get(stage, key) if cache else None
    kept = folder is None or BakeFolder(folder).is_current(key)
    if hit is not None and "std" in hit and kept:
        return hit["texel"], hit["irradiance"], hit["std"]
    r = bake(rt, scene, strong, plan=plan)
    r.key = key
    out = (r.samples.texel, r.irradiance @ LUMINANCE, r.std_error)
    if cache:
        cache.put(stage, key, {"texel": out[0], "irradiance": out[1], "std": out[2]})
    if folder is not None:
        write_bake_outputs(rt, r, folder, preview=False)
    return out


def sweep(rt, spec: str, load, base: BakeSettings, vary: dict[str, list],
          reference: str = "auto", progress=None, cache=None,
          flip_dir: Path | None = None) -> tuple[list[dict], str]:
    """Rows of settings, time, rays and errors; and which reference was used. `reference`:
    auto (the closed form, else converged), analytic, converged, or an earlier bake's folder.
    `cache` (a gi.bake.cache.StageCache) keeps converged references between sweeps.
    `flip_dir`: each bake's mean FLIP against a reference bake folder too (gi.output.perceptual:
    the folders and renders go there; a closed-form reference has no folder, so no FLIP)."""

    closed = analytic_reference(spec) if reference in ("auto", "analytic") else None
    if reference == "analytic" and closed is None:
        raise SettingError("reference", "analytic", f"{spec} has no closed form: use converged")
    folder = None if reference in ("auto", "analytic", "converged") else Path(reference)
    if "lmax" in vary:
        plan = make_plan(load(), base)
        if plan.environment != "sh":
            raise SettingError("vary", "lmax", f"{spec}'s environment is {plan.environment} here "
                          "(SH is used only for an unoccluded, non-uniform environment), so "
                          "lmax changes nothing")
    keys = list(vary)
    combos = list(itertools.product(*(vary[k] for k in keys))) or [()]

    def settings_of(combo) -> BakeSettings:
        return replace(base, **{SETTING_NAME.get(k, k): v for k, v in zip(keys, combo)}).check()

    for combo in combos:  # a bad value is refused before anything is baked
        settings_of(combo)
    # one untimed bake first, so the first row's time is not the kernels' compile time
    bake(rt, load(), replace(settings_of(combos[0]), directions=1, light_samples=1))
    ref_directions = min(max(REFERENCE_DIRECTIONS,
                             4 * max(settings_of(c).directions for c in combos)), MAX_DIRECTIONS)
    flip_dir = None if closed is not None else flip_dir
    judges: dict[Path, FlipJudge] = {}
    rows = []
    for n, combo in enumerate(combos):
        settings = settings_of(combo)
        ref_std = 0.0
        scene: Scene = load()
        t = time.perf_counter()
        result = bake(rt, scene, settings)
        seconds = time.perf_counter() - t
        ref_folder = folder
        if closed is not None:
            ref = closed(result.samples.position.astype(float))
        elif folder is not None:
            ref = reference_from_folder(folder, result.samples.texel)
        else:
            ref_folder = None if flip_dir is None else \
                flip_dir / f"reference-r{settings.resolution}-d{settings.texel_density}"
            texel, ref, ref_std = converged_reference(rt, load, settings, ref_directions, cache,
                                                      ref_folder)
            if not np.array_equal(texel, result.samples.texel):
                raise GiError("the converged reference has another atlas: keep the resolution")
        row = dict(zip(keys, combo))
        row.update({"seconds": round(seconds, 4),
                    "rays": int(result.rays["direct"] + result.rays["gather"]),
                    "bounces_run": result.bounces_run})
        row.update(errors(result.irradiance, ref, result.std_error, ref_std,
                          result.calibration.z95))
        if flip_dir is not None:
            if ref_folder not in judges:
                judges[ref_folder] = FlipJudge(ref_folder, flip_dir / "renders" /
                                               f"reference-{len(judges)}")
            write_bake_outputs(rt, result, flip_dir / f"bake-{n}", preview=False)
            judged = judges[ref_folder].judge(flip_dir / f"bake-{n}", f"bake-{n}")
            row["flip_mean"] = round(judged["flip_mean"], 5)
        rows.append(row)
        if progress:
            progress("sweep", n + 1, len(combos))
    used = ("analytic" if closed is not None else f"the bake in {folder}" if folder is not None
            else "converged bake")
    return rows, used


def pareto(rows: list[dict], key: str = "rel_mean") -> list[int]:
    """Indices of the rows no other row beats in both time and error."""
    order = sorted(range(len(rows)), key=lambda i: (rows[i]["seconds"], rows[i][key]))
    front, best = [], np.inf
    for i in order:
        if rows[i][key] < best:
            front.append(i)
            best = rows[i][key]
    return front


def write_sweep(folder: Path, spec: str, rows: list[dict], reference: str) -> list[Path]:
    folder = Path(folder)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(folder / "sweep.csv", buf.getvalue())
    write_json_atomic(folder / "sweep.json", {"scene": spec, "reference": reference,
                                              "rows": rows, "pareto": pareto(rows)})
    write_bytes_atomic(folder / "pareto.png", pareto_png(rows, spec, reference))
    return [folder / "sweep.csv", folder / "sweep.json", folder / "pareto.png"]


def pareto_png(rows: list[dict], spec: str, reference: str) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measures = [("rel_mean", "mean relative error of E")] + (
        [("flip_mean", "mean FLIP of the rendered views")] if "flip_mean" in rows[0] else [])
    fig, axes = plt.subplots(1, len(measures), figsize=(6 * len(measures), 4), dpi=100,
                             squeeze=False)
    t = np.array([r["seconds"] for r in rows])
    for ax, (key, what) in zip(axes[0], measures):
        e = np.array([max(r[key], 1e-9) for r in rows])
        ax.loglog(t, e, "o", color="0.6", label="settings")
        front = pareto(rows, key)
        ax.loglog(t[front], e[front], "-o", color="C3", label="Pareto front")
        for i in front:
            label = ", ".join(f"{k}={rows[i][k]}" for k in rows[i] if k in VARY_KEYS)
            ax.annotate(label, (t[i], e[i]), fontsize=7, xytext=(4, 4),
                        textcoords="offset points")
        ax.set_xlabel("bake time (s)")
        ax.set_ylabel(what)
        ax.set_title(f"{spec} (reference: {reference})", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    out = io.BytesIO()
    fig.savefig(out, format="png")
    plt.close(fig)
    return out.getvalue()


def table(rows: list[dict]) -> str:
    keys = list(rows[0])
    lines = [" | ".join(keys), " | ".join("---" for _ in keys)]
    for r in rows:
        lines.append(" | ".join(f"{r[k]:.4g}" if isinstance(r[k], float) else str(r[k])
                                for k in keys))
    return "\n".join(lines)
