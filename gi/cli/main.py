"""`gi-bake`: the command line. Each subcommand is a thin call into the Python API.

Errors a user can cause are `GiError`s: printed as one line, exit status 1. Ctrl-C exits 130
with nothing half-written (every output is renamed into place only when complete).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from gi.core.errors import GiError


def _warn(msg: str) -> None:
    print(f"gi-bake: warning: {msg}", file=sys.stderr)


def _info(msg: str, quiet: bool = False) -> None:
    if not quiet:
        print(msg, file=sys.stderr)


def cmd_devices(args: argparse.Namespace) -> int:
    from gi.core.runtime import device_label, list_devices, select_device

    devices = list_devices()
    chosen = select_device(args.device)
    for i, d in enumerate(devices):
        mark = "*" if d.int_ptr == chosen.int_ptr else " "
        kind = "GPU" if d.type & 4 else "CPU" if d.type & 2 else "other"
        print(f"{mark} {i}: {device_label(d)} [{kind}, {d.max_compute_units} compute units, "
              f"{d.global_mem_size / 2**30:.1f} GiB, {d.version.strip()}]")
    print(f"using {device_label(chosen)} (override with --device or GI_DEVICE: index or name)")
    return 0


def _run_sh(env, args: argparse.Namespace, out_dir: Path | None) -> int:
    from gi.core.runtime import get_runtime
    from gi.sh.environment import compute_sh, write_sh_outputs

    if env.repaired:
        _warn(f"{env.repaired} texels were NaN, Inf or negative and were set to 0")
    rt = get_runtime(args.device)
    result = compute_sh(rt, env, args.lmax, args.window, args.method)
    if out_dir is not None:
        files = write_sh_outputs(rt, result, out_dir, args.alm_size, args.alm)
        _info(f"wrote {', '.join(str(f) for f in files)}", args.json)
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        _info(f"{env.layout.kind} {env.layout.n}, lmax {result.lmax}, window {result.window_name},"
              f" projected in {1e3 * result.timings['projection_s']:.1f} ms on {rt.label}")
    return 0


def _check_sh_args(args: argparse.Namespace) -> None:
    from gi.sh.basis import check_lmax

    check_lmax(args.lmax)
    if not 2 <= args.alm_size <= 4096:
        raise GiError(f"--alm-size {args.alm_size} is out of range: use 2..4096")


def cmd_sh(args: argparse.Namespace) -> int:
    from gi.envmap.load import load_envmap

    _check_sh_args(args)
    env = load_envmap(args.envmap, args.layout)
    out_dir = Path(args.output) if args.output else (None if args.json else Path("."))
    return _run_sh(env, args, out_dir)


def cmd_demo(args: argparse.Namespace) -> int:
    """The embedded default scene (the Cornell box) baked, and the SH of the default sky."""
    from gi.envmap.load import sky
    from gi.envmap.layout import Layout

    out = Path(args.output)
    args.target_error = args.time_budget = None
    _bake_scene(args, DEMO_SCENE, out)
    # The SH side: a blue sky over black ground with a sun 1e5 times the zenith (the brief's
    # HDR case), projected and windowed automatically.
    sh_args = argparse.Namespace(lmax=2, window="auto", method="onthefly", alm="analytic",
                                 alm_size=64, json=False, device=args.device)
    _run_sh(sky(Layout("equirect", 256), sun_radiance=1e5), sh_args, out / "sh")
    _info(f"demo outputs are in {out.resolve()}: open preview.png (the bake) and "
          "sh/preview.png (the SH irradiance of a sky); `gi-view DIR` shows the bake, `gi-view DIR/sh` the SH")
    return 0


DEMO_SCENE = "builtin:cornell"


def _bake_settings(args: argparse.Namespace, scene):
    from gi.bake.settings import BakeSettings

    cfg = scene.settings
    uv = _uv_settings(args, scene)
    bounces = args.bounces if args.bounces is not None else cfg.get("bounces", 3)
    if isinstance(bounces, str) and bounces != "auto":
        try:
            bounces = int(bounces)
        except ValueError:
            raise GiError(f"--bounces {bounces!r}: a whole number or auto") from None
    return BakeSettings(
        texel_density=uv.texel_density, resolution=uv.resolution, padding=uv.padding,
        directions=args.directions if args.directions is not None
        else int(cfg.get("directions", 256)),
        bounces=bounces, estimator=args.estimator, light_samples=args.light_samples,
        seed=args.seed if args.seed is not None else int(cfg.get("seed", 1)),
        env_lmax=args.env_lmax, shadows=args.shadows,
        shadow_map_resolution=args.shadow_map_resolution, shadow_bias=args.shadow_bias,
        shadow_pcf=args.shadow_pcf, visibility=args.visibility,
        peel_resolution=args.peel_resolution, peel_layers=args.peel_layers,
        leak_guard=not args.no_leak_guard, stitch=not args.no_stitch, denoise=args.denoise,
    ).check()


class _Progress:
    """A one-line progress bar on stderr for passes that take more than a moment."""

    def __init__(self, quiet: bool):
        import time

        self.quiet, self.start, self.last = quiet or not sys.stderr.isatty(), time.time(), ""

    def __call__(self, what: str, done: int, total: int) -> None:
        if self.quiet:
            return
        width = 30
        filled = int(width * done / max(total, 1))
        line = f"\r{what:7s} [{'#' * filled}{'.' * (width - filled)}] {done}/{total}"
        if line != self.last:
            sys.stderr.write(line + ("\n" if done >= total and what != "bounce" else ""))
            sys.stderr.flush()
            self.last = line


def cmd_bake(args: argparse.Namespace) -> int:
    distributed = args.cluster is not None or args.workers is not None
    if distributed and (args.target_error is not None or args.time_budget is not None):
        raise GiError("--target-error and --time-budget run on one device for now: drop "
                      "--cluster/--workers")
    if not distributed:
        _bake_scene(args, args.scene, Path(args.output))
        return 0
    from gi.bake.distributed import dask_client

    with dask_client(args.cluster, args.workers) as client:
        _bake_scene(args, args.scene, Path(args.output), client)
    return 0


def cmd_batch(args: argparse.Namespace) -> int:
    """Bake many scenes, one folder each; a scene that fails fails alone."""
    from contextlib import nullcontext

    args.target_error = args.time_budget = None
    root = Path(args.output)
    names = _folder_names(args.scenes)
    failed: list[tuple[str, str]] = []
    distributed = args.cluster is not None or args.workers is not None
    if distributed:
        from gi.bake.distributed import dask_client
    with dask_client(args.cluster, args.workers) if distributed else nullcontext() as client:
        for n, (spec, name) in enumerate(zip(args.scenes, names), 1):
            _info(f"[{n}/{len(args.scenes)}] {spec} -> {root / name}")
            try:
                _bake_scene(args, spec, root / name, client)
            except Exception as err:  # noqa: BLE001 - one scene's failure must not stop the rest
                text = str(err) if isinstance(err, GiError) else f"{type(err).__name__}: {err}"
                _warn(text if text.startswith(spec) else f"{spec}: {text}")
                failed.append((spec, text))
    _info(f"baked {len(args.scenes) - len(failed)} of {len(args.scenes)} scenes into "
          f"{root.resolve()}" + (f"; failed: {', '.join(s for s, _ in failed)}" if failed
                                 else ""))
    return 1 if failed else 0


def _folder_names(specs: list[str]) -> list[str]:
    """An output folder name per scene: the built-in's name or the file's stem, made unique."""
    import re

    names, seen = [], {}
    for spec in specs:
        base = spec[len("builtin:"):] if spec.startswith("builtin:") else Path(spec).stem
        base = re.sub(r"[^A-Za-z0-9_.-]+", "_", base).strip("._") or "scene"
        seen[base] = seen.get(base, 0) + 1
        names.append(base if seen[base] == 1 else f"{base}-{seen[base]}")
    return names


def _bake_scene(args: argparse.Namespace, spec: str, out: Path, client=None) -> None:
    """One scene baked into `out` by `args` (on `client`'s cluster when given)."""
    import time

    from gi.bake.adaptive import bake_in_budget, bake_to_target, first_settings
    from gi.bake.pipeline import bake
    from gi.output.write import write_bake_outputs
    from gi.bake.plan import make_plan
    from gi.core.runtime import get_runtime
    from gi.bake.cache import StageCache, bake_key

    t0 = time.perf_counter()
    scene = _load(spec)
    adaptive = args.target_error is not None or args.time_budget is not None
    directions = args.directions
    if adaptive and directions is None and "directions" not in scene.settings:
        args.directions = 16  # a cheap start: the rounds add directions where they are needed
    settings = _bake_settings(args, scene)
    args.directions = directions
    if adaptive:
        settings = first_settings(settings, args.target_error)
    rt = get_runtime(args.device)
    load_s = time.perf_counter() - t0
    plan = make_plan(scene, settings, args.all_effects)
    key = bake_key(scene, settings, plan, {"target_error": args.target_error,
                                           "time_budget": args.time_budget})
    if _bake_is_current(out, key):
        _info(f"{out.resolve()} is up to date: the scene and settings are unchanged, nothing "
              "to do")
        return
    progress, cache = _Progress(args.quiet), StageCache(out / ".gi-cache")
    if args.target_error is not None:
        result = bake_to_target(rt, scene, settings, args.target_error, plan, cache, progress)
    elif args.time_budget is not None:
        result = bake_in_budget(rt, scene, settings, args.time_budget, plan, cache, progress)
    elif client is not None:
        from gi.bake.distributed import dask_passes

        result = bake(rt, scene, settings, plan=plan, cache=cache, progress=progress,
                      passes=dask_passes(client, progress, visibility=settings.visibility))
    else:
        result = bake(rt, scene, settings, plan=plan, cache=cache, progress=progress)
    result.key = key
    if result.adaptive:
        _report_adaptive(result.adaptive)
    for w in result.atlas.layout.warnings:
        _warn(w)
    if result.converged is False:
        _warn(f"auto bounces stopped at {result.bounces_run} without meeting the tolerance")
    if result.peel_overflow:
        _warn(f"--visibility peel: {result.peel_overflow} layer fragments did not fit "
              f"--peel-layers {settings.peel_layers}; raise it for exact visibility")
    if result.reused:
        _info(f"reused from the last bake: {', '.join(result.reused)} (inputs unchanged)")
    t_probes = time.perf_counter()
    from gi.probes.grid import bake_probes, write_probes

    probes = bake_probes(rt, result, out) if plan.probes else None
    extra = {"load": load_s}
    if probes is not None:
        write_probes(out, probes)
        extra["probes"] = time.perf_counter() - t_probes
        inside = int(probes.inside.sum())
        _info(f"probes: {len(probes.keys)} ({len(probes.recomputed)} captured, "
              f"{len(probes.keys) - len(probes.recomputed)} unchanged and reused"
              f"{f', {inside} inside geometry' if inside else ''})")
    write_bake_outputs(rt, result, out, extra, _warn)
    t = result.timings
    _info(f"baked {scene.name}: {result.atlas.layout.width}x{result.atlas.layout.height} "
          f"atlas, {len(result.samples.texel)} texels, {_directions(result)} directions, "
          f"{result.bounces_run} bounces in {time.perf_counter() - t0:.1f} s ("
          + ("the gather record reused" if "record" in result.reused else
             f"depth separation {t['trace_s']:.1f} s" if settings.visibility == "peel" else
             f"trace {result.rays['gather'] / max(t['trace_s'], 1e-9) / 1e6:.1f} Mrays/s")
          + ")")
    _info(f"wrote {out.resolve()} (lightmap.exr, baked.glb, report.json, preview.png)")


def _directions(result) -> str:
    d = result.adaptive["directions"] if result.adaptive else None
    return f"{d['min']}..{d['max']}" if d and d["min"] != d["max"] else \
        str(d["min"] if d else result.settings.directions)


def _report_adaptive(info: dict) -> None:
    err, d = info["estimated_error_95"], info["directions"]
    goal = (f"target error {info['goal']:g}" if info["mode"] == "target-error"
            else f"time budget {info['goal']:g} s")
    _info(f"{goal}: {'met' if info['met'] else 'NOT met'}; estimated 95% relative error "
          f"mean {err['mean']:.3g}, max {err['max']:.3g} after {info['rounds']} refinement "
          f"rounds; directions per texel {d['min']}..{d['max']} (mean {d['mean']:.0f})")
    if not info["met"]:
        _warn(f"the {goal} was not met: see report.json's adaptive section")


BAKE_OUTPUTS = ("lightmap.exr", "direct.exr", "radiance.exr", "error.exr", "baked.glb",
                "baked_unlit.glb", "texels.npz", "report.json", "preview.png")


def _bake_is_current(out: Path, key: str) -> bool:
    """Whether `out` holds a complete bake made from exactly these inputs."""
    try:
        report = json.loads((out / "report.json").read_text())
    except (OSError, ValueError):
        return False
    return report.get("bake_key") == key and all((out / f).is_file() for f in BAKE_OUTPUTS)


def cmd_plan(args: argparse.Namespace) -> int:
    from gi.bake.estimate import estimate
    from gi.bake.plan import make_plan
    from gi.core.runtime import get_runtime

    scene = _load(args.scene)
    settings = _bake_settings(args, scene)
    plan = make_plan(scene, settings, args.all_effects)
    print(f"plan for {scene.name}:")
    for line in plan.lines():
        print("  " + line)
    est = estimate(get_runtime(args.device), scene, settings, plan)
    print(f"estimate: {est['texels']} texels, {est['rays']:,} rays, {est['memory_mib']} MiB on "
          f"the device, about {est['seconds']} s of tracing at {est['rays_per_s']:,} rays/s "
          "(measured now)" + (f"; not timed: {', '.join(est['not_timed'])}"
                              if est["not_timed"] else ""))
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from gi.core.runtime import get_runtime
    from gi.scene.file import load_scene
    from gi.output.sweep import parse_vary, sweep, table, write_sweep

    from gi.bake.cache import StageCache

    vary = parse_vary(args.vary or [])
    scene = _load(args.scene)
    base = _bake_settings(args, scene)
    if args.reference not in ("auto", "analytic", "converged") and not Path(
            args.reference).is_dir():
        raise GiError(f"--reference {args.reference}: use auto, analytic, converged or the "
                      "folder of an earlier gi-bake bake")
    rows, reference = sweep(get_runtime(args.device), args.scene,
                            lambda: load_scene(args.scene), base, vary, args.reference,
                            _Progress(args.quiet), StageCache(Path(args.output) / ".gi-cache"))
    print(table(rows))
    files = write_sweep(Path(args.output), args.scene, rows, reference)
    _info(f"reference: {reference}; wrote {', '.join(str(f) for f in files)}")
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    from gi.output.inspect import inspect_bake

    size = _size(args.size)
    out = inspect_bake(Path(args.folder), args.show, args.screenshot, size)
    if out is not None:
        _info(f"wrote {out.resolve()}")
    return 0


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.split(","))
        if w < 16 or h < 16 or w > 8192 or h > 8192:
            raise ValueError
    except ValueError:
        raise GiError(f"--size {text!r}: WIDTH,HEIGHT in pixels, 16..8192 each") from None
    return w, h


def cmd_sample(args: argparse.Namespace) -> int:
    from gi.output.sample import sample_points

    for row in sample_points(Path(args.folder), Path(args.points)):
        print(",".join(f"{v:.6g}" for v in row))
    return 0


def _add_bake_options(p: argparse.ArgumentParser, scene: bool = True) -> None:
    _add_atlas_options(p, scene)
    p.add_argument("--directions", type=int, default=None, help="gather rays per texel (256)")
    p.add_argument("--bounces", default=None, help="indirect bounces, or auto (default 3)")
    p.add_argument("--estimator", choices=["cosine", "uniform"], default="cosine",
                   help="gather sampling: cosine-weighted, or uniform as the paper's eq. 11")
    p.add_argument("--light-samples", type=int, default=16,
                   help="area-light samples per texel")
    p.add_argument("--seed", type=int, default=None, help="random seed (same seed, same bake)")
    p.add_argument("--env-lmax", type=int, default=None,
                   help="SH band limit of an unoccluded environment (default: the planner's)")
    p.add_argument("--shadows", choices=["rays", "map"], default="rays",
                   help="directional lights' shadows: ray-traced, or a depth-buffer shadow map "
                   "(paper §6.2)")
    p.add_argument("--shadow-map-resolution", type=int, default=2048,
                   help="shadow map pixels per side (2048)")
    p.add_argument("--shadow-bias", type=float, default=0.5,
                   help="shadow map depth bias in map pixels (0.5)")
    p.add_argument("--shadow-pcf", type=int, default=1,
                   help="percentage-closer filter radius in map pixels (1: 3x3 taps)")
    p.add_argument("--visibility", choices=["rays", "peel"], default="rays",
                   help="what the gather sees: ray casting, or depth separation along global "
                   "directions (paper §6.3)")
    p.add_argument("--peel-resolution", type=int, default=256,
                   help="pixels per side of each direction's projection (256)")
    p.add_argument("--peel-layers", type=int, default=64,
                   help="depth layers kept per pixel (64)")
    p.add_argument("--no-leak-guard", action="store_true",
                   help="keep texels whose sample point is inside geometry (default: reject "
                   "them and fill them from their neighbours)")
    p.add_argument("--no-stitch", action="store_true",
                   help="leave UV seams as baked (default: stitch smooth seams)")
    p.add_argument("--denoise", action="store_true",
                   help="Open Image Denoise's lightmap filter, chart by chart")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--all-effects", action="store_true",
                   help="simulate every effect, even those the plan proves absent")


def _uv_settings(args: argparse.Namespace, scene):
    from gi.atlas.uv import DEFAULT_RESOLUTION, UVSettings

    cfg = scene.settings
    density = args.texel_density if args.texel_density is not None else cfg.get("texel_density")
    resolution = args.resolution or cfg.get("resolution") or DEFAULT_RESOLUTION
    if args.resolution:
        density = None if args.texel_density is None else density  # the flag wins
    per_object = (args.atlas or cfg.get("atlas", "shared")) == "per-object"
    return UVSettings(density, int(resolution), int(args.padding or cfg.get("padding", 2)),
                      per_object).check()


def _load(spec: str):
    from gi.scene.file import load_scene

    scene = load_scene(spec)
    for w in scene.warnings:
        _warn(w)
    return scene


def cmd_info(args: argparse.Namespace) -> int:
    from gi.atlas.report import scene_summary

    from gi.scene.file import load_scene

    scene = load_scene(args.scene)  # its warnings are part of the summary
    for line in scene_summary(scene, _uv_settings(args, scene)):
        print(line)
    return 0


def cmd_atlas(args: argparse.Namespace) -> int:
    from gi.atlas.raster import build_atlases
    from gi.atlas.report import atlas_record, write_atlas_json, write_atlas_outputs
    from gi.core.runtime import get_runtime
    from gi.atlas.seams import find_seams

    scene = _load(args.scene)
    settings = _uv_settings(args, scene)
    rt = get_runtime(args.device)
    out = Path(args.output)
    atlases = build_atlases(rt, scene, settings)
    records = []
    for i, atlas in enumerate(atlases):
        layout = atlas.layout
        for w in layout.warnings:
            _warn(w)
        seams = find_seams(scene, layout)
        record = atlas_record(atlas, seams)
        if record["overlapping_texels"]:
            _warn(f"atlas {i}: {record['overlapping_texels']} texels are covered twice "
                  "(overlapping UVs)")
        suffix = f"_{i}" if len(atlases) > 1 else ""
        write_atlas_outputs(atlas, out, suffix)
        records.append(record)
        _info(f"atlas{suffix or ''}: {layout.width}x{layout.height}, {record['charts']} charts, "
              f"{100 * record['texel_utilization']:.0f}% of texels used, {len(seams)} seam "
              f"edges; unwrap {layout.seconds:.2f} s ({layout.method}), rasterise "
              f"{atlas.seconds:.2f} s")
    write_atlas_json(out / "atlas.json", scene, records)
    _info(f"wrote the atlases to {out.resolve()} (charts.png shows the charts)")
    return 0


def _add_cluster_options(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group()
    where.add_argument("--cluster", default=None, metavar="ADDRESS",
                       help="run the work units on the Dask scheduler at ADDRESS "
                            "(e.g. tcp://host:8786)")
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="run the work units on a local Dask cluster of N processes")


def _add_atlas_options(p: argparse.ArgumentParser, scene: bool = True) -> None:
    if scene:
        p.add_argument("scene", help="a .gltf/.glb/.obj/.ply, a .toml scene file or "
                       "builtin:NAME")
    p.add_argument("--texel-density", type=float, default=None, help="texels per metre")
    p.add_argument("--resolution", type=int, default=None,
                   help="atlas side in texels (default 512) when no density is given")
    p.add_argument("--padding", type=int, default=None, help="texels between charts (>= 2)")
    p.add_argument("--atlas", choices=["shared", "per-object"], default=None,
                   help="one atlas for all static meshes, or one each")


def _add_sh_options(p: argparse.ArgumentParser, lmax: int, window: str) -> None:
    p.add_argument("--lmax", type=int, default=lmax, help="SH band limit, 0..8")
    p.add_argument("--window", default=window, choices=["none", "hann", "lanczos", "auto"],
                   help="deringing window (auto: the mildest that keeps E >= 0)")
    p.add_argument("--method", default="onthefly", choices=["onthefly", "table"],
                   help="evaluate Y_lm per texel, or read the paper's Y_lm dw table")
    p.add_argument("--alm", default="analytic", choices=["analytic", "numeric"],
                   help="A_lm table: Ahat_l Y_lm(n), or the paper's eq. 9 sum")
    p.add_argument("--alm-size", type=int, default=64, help="A_lm normal-map side M")
    p.add_argument("--json", action="store_true",
                   help="print sh.json to stdout (and nothing else there)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gi-bake", description="gi: precomputed diffuse global illumination on OpenCL — "
        "SH irradiance environment maps and lightmap bakes (docs/ in the repository)")
    parser.add_argument("--device", default=None,
                        help="OpenCL device: index or name substring (default: $GI_DEVICE, "
                             "else a GPU, else the CPU)")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("devices", help="list OpenCL devices and the one gi uses")
    p.set_defaults(func=cmd_devices)

    p = sub.add_parser("sh", help="SH coefficients and irradiance of an environment map")
    p.add_argument("envmap", help=".exr or .hdr: equirect 2N x N, paraboloid N x 2N, cube strip")
    p.add_argument("--layout", default="auto",
                   choices=["auto", "equirect", "cube", "paraboloid"])
    p.add_argument("-o", "--output", default=None, help="output folder (default: .)")
    _add_sh_options(p, lmax=2, window="none")
    p.set_defaults(func=cmd_sh)

    p = sub.add_parser("info", help="what a scene holds and what its atlas will need")
    _add_atlas_options(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("atlas", help="lightmap UVs and the position/normal/... atlases")
    _add_atlas_options(p)
    p.add_argument("-o", "--output", default="atlas", help="output folder")
    p.set_defaults(func=cmd_atlas)

    p = sub.add_parser("bake", help="bake lightmaps: direct light, gather, bounces")
    _add_cluster_options(p)
    goal = p.add_mutually_exclusive_group()
    goal.add_argument("--target-error", type=float, default=None, metavar="E",
                      help="refine texels until each one's estimated 95%% relative error is "
                           "at most E (e.g. 0.02); starts at 16 directions")
    goal.add_argument("--time-budget", type=float, default=None, metavar="S",
                      help="the lowest estimated error reachable in S seconds, refining the "
                           "worst texels first")
    _add_bake_options(p)
    p.add_argument("-o", "--output", default="bake", help="output folder")
    p.set_defaults(func=cmd_bake)

    p = sub.add_parser("batch", help="bake many scenes, one output folder each, on a Dask "
                       "cluster (--cluster/--workers) or here")
    p.add_argument("scenes", nargs="+", help="scene files or builtin:NAME")
    _add_cluster_options(p)
    _add_bake_options(p, scene=False)
    p.add_argument("-o", "--output", default="batch", help="the folder of the output folders")
    p.set_defaults(func=cmd_batch)

    p = sub.add_parser("plan", help="which effects will be simulated, which skipped, and why")
    _add_bake_options(p)
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("sweep", help="what accuracy costs in time: a table and a Pareto plot")
    _add_bake_options(p)
    p.add_argument("--vary", action="append", metavar="NAME=V1,V2",
                   help="directions, bounces, resolution, light_samples or lmax (the SH band "
                        "limit of an unoccluded environment); repeatable")
    p.add_argument("--reference", default="auto", metavar="auto|analytic|converged|DIR",
                   help="the closed form of a built-in (auto when it has one), else a "
                        "converged bake (cached in DIR/.gi-cache), or an earlier bake's folder")
    p.add_argument("-o", "--output", default="sweep", help="output folder")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("inspect", help="the baked meshes in 3D coloured by irradiance, error, "
                       "variance, charts, probes or the leak guard's rejected texels (pyvista)")
    p.add_argument("folder", help="a folder written by gi-bake bake")
    p.add_argument("--show", default="error", choices=["irradiance", "error", "variance",
                                                       "charts", "probes", "rejected"])
    p.add_argument("--screenshot", default=None, metavar="OUT.png",
                   help="render off-screen to a PNG instead of opening a window")
    p.add_argument("--size", default="960,720", help="window or image size WIDTH,HEIGHT")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("sample", help="baked irradiance at points (CSV x,y,z in, CSV out)")
    p.add_argument("folder", help="a folder written by gi-bake bake")
    p.add_argument("--points", required=True, help="CSV with columns x,y,z")
    p.set_defaults(func=cmd_sample)

    p = sub.add_parser("demo", help="bake the embedded default scene (the Cornell box)")
    p.add_argument("-o", "--output", default="gi-demo", help="output folder")
    _add_bake_options(p, scene=False)
    p.set_defaults(func=cmd_demo, scene=None)
    for sub_parser in sub.choices.values():  # --device also after the subcommand
        sub_parser.add_argument("--device", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    return parser


def _terminate_like_interrupt() -> None:
    """SIGTERM unwinds like Ctrl-C, so temporary files are removed and finished outputs kept."""
    import signal

    def handler(_signum, _frame):
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (the API used from a worker): leave it be
        pass


def main(argv: list[str] | None = None) -> int:
    import faulthandler

    faulthandler.enable()  # a crash inside a driver (OpenCL, GL) still says where it was
    args = build_parser().parse_args(argv)
    _terminate_like_interrupt()
    try:
        return args.func(args)
    except GiError as err:
        print(f"gi-bake: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("gi-bake: interrupted; finished outputs are intact, none is half-written",
              file=sys.stderr)
        return 130
    except Exception as err:  # a bug in gi, not the user's input: one line unless debugging
        if os.environ.get("GI_DEBUG"):
            raise
        print(f"gi-bake: internal error: {type(err).__name__}: {err} "
              "(set GI_DEBUG=1 for the traceback, and please report it)", file=sys.stderr)
        return 70
