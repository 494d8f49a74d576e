"""The bake commands: `demo`, `bake`, `batch`, `plan` and `sweep`. Every one of them bakes
through gi.bake.pipeline.bake (or gi.bake.adaptive's rounds over it) and writes through
gi.output.folder.BakeFolder."""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
import threading
import time
from contextlib import contextmanager, nullcontext
from pathlib import Path

from gi.bake.adaptive import bake_in_budget, bake_to_target, first_settings
from gi.bake.cache import StageCache, bake_key, shared_cache
from gi.bake.distributed import dask_client, dask_passes
from gi.bake.estimate import estimate
from gi.bake.pipeline import bake
from gi.bake.result import BakeResult
from gi.bake.plan import make_plan
from gi.cli.console import Console, info, warn
from gi.cli.options import (add_bake_options, add_cluster_options, allow_outside, bake_settings,
                            in_flags, lighting)
from gi.cli.sh import run_sh
from gi.core.errors import GiError, SettingError
from gi.core.isolate import fork_imports_nothing
from gi.core.runtime import get_runtime
from gi.envmap.layout import Layout
from gi.envmap.load import sky
from gi.output.folder import SUMMARY, BakeFolder, cache_dir, writing_bake
from gi.output.sweep import parse_vary, sweep, table, write_sweep
from gi.output.preview import PreviewRender
from gi.output.write import write_bake_outputs
from gi.probes.bake import bake_probes
from gi.probes.grid import ProbeSet
from gi.scene.file import load_scene
from gi.scene.model import Scene
from gi.output.recipe import recipe_toml

DEMO_SCENE = "builtin:cornell"
# what a bake imports of scipy, where used (gi.bake.sparse, calibrate, gi.atlas.charts)
SCIPY_IN_A_BAKE = ("scipy.ndimage", "scipy.sparse.csgraph", "scipy.special")


def preload_scipy() -> None:
    """Import SCIPY_IN_A_BAKE on a thread of its own, now: that import (0.3-0.4 s on this
    2-core machine, most of it scipy's own docstring work) then runs while the bake loads its
    scene and starts OpenCL, not before. A fork waits for it (`wait_before_fork`): a child
    forked mid-import would inherit that module's lock held by a thread it does not have, and
    hang on its own import of it. A failure is left to the import where the module is used,
    which reports it."""
    def imports() -> None:
        try:
            for name in SCIPY_IN_A_BAKE:
                importlib.import_module(name)
        except Exception:
            pass

    if all(name in sys.modules for name in SCIPY_IN_A_BAKE):
        return
    thread = threading.Thread(target=imports, name="gi-preload-scipy", daemon=True)
    thread.start()
    if hasattr(os, "register_at_fork"):
        os.register_at_fork(before=lambda: wait_before_fork(thread))


def wait_before_fork(thread: threading.Thread) -> None:
    """Join the preload `thread` before a fork, unless the child imports nothing
    (gi.core.isolate.fork_imports_nothing: the UV unwrapper's children, which then start
    without waiting ~0.2 s for scipy)."""
    if not fork_imports_nothing():
        thread.join()


def load(spec: str, args: argparse.Namespace, say: Console | None = None) -> Scene:
    """A scene, its load warnings said (through `say`'s log format when given)."""
    scene = load_scene(spec, allow_outside(args), lighting(args))
    for w in scene.warnings:
        (say.warn if say else warn)(w)
    return scene


def cmd_demo(args: argparse.Namespace) -> int:
    """The embedded default scene (the Cornell box) baked, and the SH of the default sky."""
    out = Path(args.output)
    args.target_error = args.time_budget = None
    bake_scene(args, DEMO_SCENE, out)
    # The SH side: a blue sky over black ground with a sun 1e5 times the zenith (the brief's
    # HDR case), projected and windowed automatically.
    sh_args = argparse.Namespace(lmax=2, window="auto", method="onthefly", alm="analytic",
                                 alm_size=64, json=False, device=args.device)
    run_sh(sky(Layout("equirect", 256), sun_radiance=1e5), sh_args, out / "sh")
    info(f"demo outputs are in {out.resolve()}: open preview.png (the bake) and "
         "sh/preview.png (the SH irradiance of a sky); `gi-view DIR` shows the bake, "
         "`gi-view DIR/sh` the SH")
    return 0


def cmd_bake(args: argparse.Namespace) -> int:
    distributed = args.cluster is not None or args.workers is not None
    if distributed and (args.target_error is not None or args.time_budget is not None):
        raise GiError("--target-error and --time-budget run on one device for now: drop "
                      "--cluster/--workers")
    out = output_folder(args, args.scene, "bake")
    if not distributed:
        bake_scene(args, args.scene, out)
        return 0
    with dask_client(args.cluster, args.workers, args.connect_timeout) as client:
        bake_scene(args, args.scene, out, client)
    return 0


def cmd_batch(args: argparse.Namespace) -> int:
    """Bake many scenes, one folder each; a scene that fails fails alone."""
    args.target_error = args.time_budget = None
    root = Path(args.output)
    names = folder_names(args.scenes)
    failed: list[tuple[str, str]] = []
    distributed = args.cluster is not None or args.workers is not None
    with dask_client(args.cluster, args.workers, args.connect_timeout) if distributed \
            else nullcontext() as client:
        for n, (spec, name) in enumerate(zip(args.scenes, names), 1):
            info(f"[{n}/{len(args.scenes)}] {spec} -> {root / name}")
            try:
                bake_scene(args, spec, root / name, client)
            except Exception as err:  # noqa: BLE001 - one scene's failure must not stop the rest
                text = in_flags(err) if isinstance(err, GiError) else \
                    f"{type(err).__name__}: {err}"
                warn(text if text.startswith(spec) else f"{spec}: {text}")
                failed.append((spec, text))
    info(f"baked {len(args.scenes) - len(failed)} of {len(args.scenes)} scenes into "
         f"{root.resolve()}" + (f"; failed: {', '.join(s for s, _ in failed)}" if failed
                                else ""))
    return 1 if failed else 0


def output_folder(args: argparse.Namespace, spec: str, kind: str) -> Path:
    """-o, else SCENE-KIND beside the current folder, said aloud: nothing lands in the
    current folder under a name the user did not see."""
    if args.output:
        return Path(args.output)
    out = Path(f"{folder_names([spec])[0]}-{kind}")
    info(f"no -o given: writing into {out.resolve()}", log=getattr(args, "log", "text"))
    return out


def folder_names(specs: list[str]) -> list[str]:
    """An output folder name per scene: the built-in's name or the file's stem, made unique
    (`a`, `a-2`, ...: a suffix never takes a name another scene has or gets)."""
    bases = []
    for spec in specs:
        base = spec[len("builtin:"):] if spec.startswith("builtin:") else Path(spec).stem
        bases.append(re.sub(r"[^A-Za-z0-9_.-]+", "_", base).strip("._") or "scene")
    names: list[str] = []
    taken = set()
    for i, base in enumerate(bases):
        name, k = base, 1
        while name in taken or (name != base and name in bases[i + 1:]):
            k += 1
            name = f"{base}-{k}"
        taken.add(name)
        names.append(name)
    return names


def bake_scene(args: argparse.Namespace, spec: str, out: Path, client=None) -> None:
    """One scene baked into `out` by `args` (on `client`'s cluster when given)."""
    t0 = time.perf_counter()
    preload_scipy()
    progress = Console(args.quiet, args.log)
    scene = load(spec, args, progress)
    target_error, time_budget = adaptive_goals(args, scene)
    adaptive = target_error is not None or time_budget is not None
    if adaptive and client is not None:  # the flags were refused before; the scene file's too
        raise GiError(f"{spec}: its [bake] target_error/time_budget run on one device for now: "
                      "drop --cluster/--workers")
    directions = args.directions
    if adaptive and directions is None and "directions" not in scene.settings:
        args.directions = 16  # a cheap start: the rounds add directions where they are needed
    settings = bake_settings(args, scene)
    args.directions = directions
    goals = {"target_error": target_error, "time_budget": time_budget}
    recipe = recipe_toml(scene.recipe, settings, goals)
    if adaptive:
        settings = first_settings(settings, target_error)
    rt = get_runtime(args.device)
    load_s = time.perf_counter() - t0
    plan = make_plan(scene, settings, args.all_effects)
    key = bake_key(scene, settings, plan, goals)
    earlier = BakeFolder(out)
    if earlier.is_current(key):
        progress.info(f"{out.resolve()} is up to date: the scene and settings are unchanged, "
                      "nothing to do")
        return
    with writing_bake(out) as folder, _preview(args, folder) as preview:
        # whole or not at all, one bake at a time; gi-view starts up beside the bake
        result = _bake_by_mode(goals, rt, scene, settings, plan, client,
                               StageCache(earlier.cache_dir(), shared_cache()), progress)
        result.key = key
        progress.close()
        _say_how_it_went(result, settings, progress)
        folder.write_recipe(recipe)
        captured: list[ProbeSet | None] = []

        def probes() -> ProbeSet | None:  # on the writer's thread for them (gi.output.write)
            captured.append(bake_probes(rt, result, earlier.earlier_probes(), progress=progress))
            return captured[-1]

        write_bake_outputs(rt, result, folder, {"load": load_s}, progress.warn,
                           preview=preview, probes=probes if plan.probes else None)
        progress.close()
        if captured and captured[0] is not None:
            p = captured[0]
            inside = int(p.inside.sum())
            progress.info(f"probes: {len(p.keys)} ({len(p.recomputed)} captured, "
                          f"{len(p.keys) - len(p.recomputed)} unchanged and reused"
                          f"{f', {inside} inside geometry' if inside else ''})")
    t = result.timings
    lay = result.atlas.layout
    pages = f" on {lay.pages} pages" if lay.pages > 1 else ""
    progress.info(f"baked {scene.name}: {lay.width}x{lay.page_height} atlas{pages}, "
         f"{len(result.samples.texel)} texels"
         + (f" (the gather at {result.gathered_texels}, blended between)"
            if result.interpolation is not None else "")
         + f", {directions_text(result)} directions, "
         f"{result.bounces_run} bounces in {time.perf_counter() - t0:.1f} s ("
         + ("the gather record reused" if "record" in result.reused else
            f"depth separation {t['trace_s']:.1f} s" if settings.visibility == "peel" else
            f"trace {result.rays['gather'] / max(t['trace_s'], 1e-9) / 1e6:.1f} Mrays/s")
         + ")")
    progress.info(f"wrote {out.resolve()} ({', '.join(SUMMARY)})")


@contextmanager
def _preview(args: argparse.Namespace, folder: BakeFolder):
    """The preview's renderer, started now (False with --no-preview); cancelled if the bake
    fails before it renders."""
    if not getattr(args, "preview", True):
        yield False
        return
    render = PreviewRender(folder.path, folder.preview_file())
    try:
        yield render
    finally:
        render.cancel()


def adaptive_goals(args: argparse.Namespace, scene: Scene) -> tuple[float | None, float | None]:
    """(target error, time budget) of one scene's bake: each flag, else the scene file's
    [bake] value. Read, never written back into `args`: in a batch one scene's file must not
    set the next scene's goal."""
    flags = (getattr(args, "target_error", None), getattr(args, "time_budget", None))
    return tuple(flag if flag is not None else scene.settings.get(key)
                 for flag, key in zip(flags, ("target_error", "time_budget")))


def _bake_by_mode(goals: dict, rt, scene: Scene, settings, plan, client,
                  cache: StageCache, progress: Console) -> BakeResult:
    """A bake by the mode asked for: to a target error, in a time budget, or plain (on a Dask
    cluster when `client` is given)."""
    if goals["target_error"] is not None:
        return bake_to_target(rt, scene, settings, goals["target_error"], plan, cache, progress)
    if goals["time_budget"] is not None:
        return bake_in_budget(rt, scene, settings, goals["time_budget"], plan, cache, progress)
    passes = None if client is None else dask_passes(client, progress,
                                                     visibility=settings.visibility)
    return bake(rt, scene, settings, plan=plan, cache=cache, progress=progress, passes=passes)


def _say_how_it_went(result: BakeResult, settings, say: Console) -> None:
    if result.adaptive:
        report_adaptive(result.adaptive, say)
    for w in result.atlas.layout.warnings:
        say.warn(w)
    if result.converged is False:
        say.warn(f"auto bounces stopped at {result.bounces_run} without meeting the tolerance")
    if result.peel_overflow:
        say.warn(f"--visibility peel: {result.peel_overflow} layer fragments did not fit "
                 f"--peel-layers {settings.peel_layers}; raise it for exact visibility")
    if result.reused:
        say.info(f"reused from an earlier bake: {', '.join(result.reused)} (inputs unchanged)")


def directions_text(result: BakeResult) -> str:
    d = result.adaptive["directions"] if result.adaptive else None
    return f"{d['min']}..{d['max']}" if d and d["min"] != d["max"] else \
        str(d["min"] if d else result.settings.directions)


def report_adaptive(adaptive: dict, say: Console) -> None:
    err, d = adaptive["estimated_error_95"], adaptive["directions"]
    goal = (f"target error {adaptive['goal']:g}" if adaptive["mode"] == "target-error"
            else f"time budget {adaptive['goal']:g} s")
    say.info(f"{goal}: {'met' if adaptive['met'] else 'NOT met'}; estimated 95% relative "
             f"error mean {err['mean']:.3g}, max {err['max']:.3g} after {adaptive['rounds']} "
             f"refinement rounds; directions per texel {d['min']}..{d['max']} (mean "
             f"{d['mean']:.0f})")
    if not adaptive["met"]:
        say.warn(f"the {goal} was not met: see report.json's adaptive section")


def cmd_plan(args: argparse.Namespace) -> int:
    scene = load(args.scene, args)
    settings = bake_settings(args, scene)
    plan = make_plan(scene, settings, args.all_effects)
    print(f"plan for {scene.name}:")
    for line in plan.lines():
        print("  " + line)
    est = estimate(get_runtime(args.device), scene, settings, plan)
    print(f"estimate: {est['texels']} texels (the gather at {est['gathered']}), {est['rays']:,} "
          f"rays, {est['memory_mib']} MiB on "
          f"the device, about {est['seconds']} s of tracing at {est['rays_per_s']:,} rays/s "
          "(measured now)" + (f"; not timed: {', '.join(est['not_timed'])}"
                              if est["not_timed"] else ""))
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    out = output_folder(args, args.scene, "sweep")
    vary = parse_vary(args.vary or [])
    scene = load(args.scene, args)
    base = bake_settings(args, scene)
    if args.reference not in ("auto", "analytic", "converged") and not Path(
            args.reference).is_dir():
        raise SettingError("reference", args.reference, "use auto, analytic, converged or the "
                           "folder of an earlier gi-bake bake")
    progress = Console(args.quiet, args.log)
    rows, reference = sweep(get_runtime(args.device), args.scene,
                            lambda: load_scene(args.scene, allow_outside(args), lighting(args)),
                            base, vary, args.reference, progress,
                            StageCache(cache_dir(out), shared_cache()),
                            None if args.no_flip else out / "flip")
    progress.close()
    print(table(rows))
    files = write_sweep(out, args.scene, rows, reference)
    info(f"reference: {reference}; wrote {', '.join(str(f) for f in files)}")
    return 0


def add_commands(sub) -> None:
    p = sub.add_parser("bake", help="bake lightmaps: direct light, gather, bounces")
    add_cluster_options(p)
    goal = p.add_mutually_exclusive_group()
    goal.add_argument("--target-error", type=float, default=None, metavar="E",
                      help="refine texels until each one's estimated 95%% relative error is "
                           "at most E (e.g. 0.02); starts at 16 directions")
    goal.add_argument("--time-budget", type=float, default=None, metavar="S",
                      help="the lowest estimated error reachable in S seconds, refining the "
                           "worst texels first")
    add_bake_options(p)
    p.add_argument("-o", "--output", default=None,
                   help="output folder (default: SCENE-bake, named after the scene)")
    p.set_defaults(func=cmd_bake)

    p = sub.add_parser("batch", help="bake many scenes, one output folder each, on a Dask "
                       "cluster (--cluster/--workers) or here")
    p.add_argument("scenes", nargs="+", help="scene files or builtin:NAME")
    add_cluster_options(p)
    add_bake_options(p, scene=False)
    p.add_argument("-o", "--output", default="batch", help="the folder of the output folders")
    p.set_defaults(func=cmd_batch)

    p = sub.add_parser("plan", help="which effects will be simulated, which skipped, and why")
    add_bake_options(p)
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("sweep", help="what accuracy costs in time: a table and a Pareto plot")
    add_bake_options(p)
    p.add_argument("--vary", action="append", metavar="NAME=V1,V2",
                   help="directions, bounces, resolution, light_samples, indirect_spacing or "
                        "lmax (the SH band limit of an unoccluded environment); repeatable")
    p.add_argument("--reference", default="auto", metavar="auto|analytic|converged|DIR",
                   help="the closed form of a built-in (auto when it has one), else a "
                        "converged bake (cached in DIR/.gi-cache), or an earlier bake's folder")
    p.add_argument("--no-flip", action="store_true",
                   help="leave out FLIP, the perceptual error of rendered views against the "
                        "reference bake (its folders and renders go in DIR/flip)")
    p.add_argument("-o", "--output", default=None,
                   help="output folder (default: SCENE-sweep, named after the scene)")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("demo", help="bake the embedded default scene (the Cornell box)")
    p.add_argument("-o", "--output", default="gi-demo", help="output folder")
    add_bake_options(p, scene=False)
    p.set_defaults(func=cmd_demo, scene=None)
