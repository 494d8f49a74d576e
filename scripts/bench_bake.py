#!/usr/bin/env python
"""Benchmark: the GI bake of `cornell` and `room`, 256 directions, 3 bounces, at 256^2 and
512^2, every texel gathered and sparse: time per pass, the gather's Mrays/s, and embree
(embreex) tracing the same rays in the same run (a sample of the gather's rays, made by the
bake's own kernel); the Cornell box's fast bake against its converged one, and Blender Cycles
(where `blender` is installed; scripts/bench_cycles.py) on the same atlas at the same error
and by FLIP beside time; the same rays at a million
triangles (bench_atlas.py's city); the whole command on the temple compound of
scripts/temple_scene.py (107k triangles, 58 materials, cut-outs) at 2048².

    .venv/bin/python scripts/bench_bake.py --write docs/bench-bake.md
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchlib import GI_BAKE, command_line, opencl_devices, publish  # noqa: E402

from bench_atlas import temple_bake, temple_line  # noqa: E402
from bench_cycles import cycles_baseline, cycles_lines  # noqa: E402

from gi.bake import BakeSettings, bake  # noqa: E402
from gi.bake.samples import ray_offset
from gi.core.runtime import (DEVICE_ENV, cannot_compile, device_buffer,  # noqa: E402
                             get_program, get_runtime, list_devices, spread)
from gi.scene.builtin import load_builtin  # noqa: E402
from gi.trace.bvh import build_bvh  # noqa: E402


def gather_rays(rt, result, count: int, directions: int | None = None):
    """`count` of the gather rays of the bake's texels (spread over the atlas), `directions`
    of them a texel (the bake's own count by default)."""
    s = result.samples
    n_dirs = directions or result.settings.directions
    texels = max(1, min(count // n_dirs, len(s.texel)))
    stride = len(s.texel) // texels
    prg = get_program(rt, "gather.cl")
    org_buf = device_buffer(rt, 12 * texels * n_dirs)
    dir_buf = device_buffer(rt, 12 * texels * n_dirs)
    prg.gather_rays(rt.queue, *spread(texels * n_dirs), s.position_buf, s.geo_normal_buf,
                    s.normal_buf, np.uint32(stride), np.float32(ray_offset(result.scene, s)),
                    np.uint32(n_dirs), np.int32(0), np.uint32(result.settings.seed),
                    np.uint32(texels * n_dirs), org_buf, dir_buf)
    import pyopencl as cl

    org = np.empty((texels * n_dirs, 3), np.float32)
    dirs = np.empty_like(org)
    cl.enqueue_copy(rt.queue, org, org_buf)
    cl.enqueue_copy(rt.queue, dirs, dir_buf)
    return org, dirs, org_buf, dir_buf


def _embree_worker(tris, org, dirs, barrier, out) -> None:
    """One process's share: its own embree scene, then its rays traced after the barrier."""
    import embreex.rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, tris)
    scene.run(org[:1000], dirs[:1000], output=1)  # built and warm
    barrier.wait()
    t = time.perf_counter()
    scene.run(org, dirs, output=1)
    out.put(time.perf_counter() - t)


def embree_all_cores(tris: np.ndarray, org: np.ndarray, dirs: np.ndarray,
                     processes: int | None = None) -> float:
    """Mrays/s of embree using the whole machine as gi does: a process a core, each with the
    scene, the rays split between them, timed from a common start to the last to finish
    (embreex's `run` loops over rays in one thread)."""
    import multiprocessing as mp
    import os

    n = processes or os.cpu_count() or 1
    ctx = mp.get_context("fork")
    barrier, out = ctx.Barrier(n), ctx.Queue()
    parts = np.array_split(np.arange(len(org)), n)
    procs = [ctx.Process(target=_embree_worker, args=(tris.astype(np.float32), org[p],
                                                      dirs[p], barrier, out)) for p in parts]
    for p in procs:
        p.start()
    seconds = max(out.get(timeout=600) for _ in procs)
    for p in procs:
        p.join()
    return len(org) / seconds / 1e6


REPEATS = 3  # timings of the same rays: the best of this many


def ratio_to_embree(rt, result, count: int,
                    directions: int | None = None) -> tuple[float, float, float]:
    """(gi Mrays/s, embree Mrays/s on one core, embree on all cores) on the same rays, each
    kernel-only / call-only, each the best of REPEATS runs."""
    import embreex.rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    from gi.atlas.raster import triangle_arrays

    tris, _, _ = triangle_arrays(result.scene, result.atlas.layout)
    org, dirs, org_buf, dir_buf = gather_rays(rt, result, count, directions)
    bvh = build_bvh(rt, tris)
    n = len(org)
    prg = get_program(rt, "trace.cl")
    outs = [device_buffer(rt, 4 * n), device_buffer(rt, 4 * n), device_buffer(rt, 8 * n)]
    args = (*bvh.kernel_args(), org_buf, dir_buf, np.uint32(n), np.float32(0.0),
            np.float32(-1.0), np.int32(0), *outs)
    prg.trace_rays(rt.queue, *spread(n), *args).wait()
    t_gi = np.inf  # each the best of REPEATS: this machine is shared
    for _ in range(REPEATS):
        t = time.perf_counter()
        prg.trace_rays(rt.queue, *spread(n), *args).wait()
        t_gi = min(t_gi, time.perf_counter() - t)
    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, tris.astype(np.float32))
    scene.run(org[:1000], dirs[:1000], output=1)
    t_em = np.inf
    for _ in range(REPEATS):
        t = time.perf_counter()
        scene.run(org, dirs, output=1)
        t_em = min(t_em, time.perf_counter() - t)
    all_cores = max(embree_all_cores(tris, org, dirs) for _ in range(REPEATS))
    return n / t_gi / 1e6, n / t_em / 1e6, all_cores


def implementations() -> list:
    """A runtime on each OpenCL implementation this machine has, PoCL (gi's default) first
    (Intel's CPU runtime where scripts/intel_opencl.sh installed it and its env is loaded:
    . .venv/intel-opencl.env)."""
    return [get_runtime(str(i)) for i, _ in opencl_devices()]


def run(resolutions, directions: int, bounces: int, sample_rays: int):
    """Each scene and atlas baked with every texel gathered (`--indirect-spacing 1`) and with
    the planner's sparse gather (auto), and the same rays traced by gi and by embree, on each
    OpenCL implementation; returns gi's default runtime and the rows."""
    runtimes = implementations()
    rows = []
    for rt, name, res in ((rt, n, r) for rt in runtimes for n in ("cornell", "room")
                          for r in resolutions):
        scene = load_builtin(f"builtin:{name}")
        row = dict(name=name, res=res, opencl=rt.device.platform.name)
        for mode, spacing in (("dense", 1), ("sparse", "auto")):
            settings = BakeSettings(resolution=res, directions=directions, bounces=bounces,
                                    indirect_spacing=spacing)
            t = time.perf_counter()
            result = bake(rt, scene, settings)
            row[mode] = dict(total=time.perf_counter() - t, **result.timings,
                             gathered=len(result.interpolation.points)
                             if result.interpolation is not None else len(result.irradiance),
                             mrays=result.rays["gather"] / result.timings["trace_s"] / 1e6)
        row["texels"] = len(result.samples.texel)
        row["gi_mr"], row["em_mr"], row["em_all"] = ratio_to_embree(rt, result, sample_rays)
        # what embree on all cores takes to trace `directions` rays from every texel
        row["em_whole"] = row["texels"] * directions / (row["em_all"] * 1e6)
        rows.append(row)
        print(f"{name} {res} ({row['opencl']}): dense {row['dense']['total']:.1f} s, sparse "
              f"{row['sparse']['total']:.1f} s; same rays: gi {row['gi_mr']:.2f}, embree "
              f"{row['em_mr']:.2f} (one core), {row['em_all']:.2f} (all cores)",
              file=sys.stderr)
    return runtimes[0], rows


def big_scene(rt, sample_rays: int, directions: int) -> dict:
    """The same-rays comparison at a million triangles: bench_atlas.py's city (1.1 M triangles
    in 252 meshes) on a 1024² atlas, `directions` gather rays a texel."""
    from bench_atlas import city_scene

    scene = city_scene()
    # a quick bake for the texels' samples: the rays compared are made from them
    result = bake(rt, scene, BakeSettings(resolution=1024, directions=16, bounces=1))
    gi_mr, em_mr, em_all = ratio_to_embree(rt, result, sample_rays, directions)
    return dict(triangles=sum(len(m.faces) for m in scene.meshes), gi_mr=gi_mr, em_mr=em_mr,
                em_all=em_all)


def target_bake(rt, reference_directions: int) -> dict:
    """builtin:cornell at 512^2 for the issue's target (<= 4.5% mean texel error against a
    converged bake): 64 directions, 16 light samples, the sparse gather, bounces to auto; its
    error against a bake with `reference_directions` directions and light samples, every
    texel gathered, bounces to auto."""
    from gi.core.color import LUMINANCE

    scene = load_builtin("builtin:cornell")
    ref = bake(rt, scene, BakeSettings(resolution=512, directions=reference_directions,
                                       light_samples=reference_directions,
                                       indirect_spacing=1, seed=99), calibrated=False)
    t = time.perf_counter()
    fast = bake(rt, scene, BakeSettings(resolution=512, directions=64, light_samples=16))
    seconds = time.perf_counter() - t
    e0, e = ref.irradiance @ LUMINANCE, fast.irradiance @ LUMINANCE
    lit = e0 > 1e-3 * e0.mean()
    rel = np.abs(e - e0)[lit] / e0[lit]
    # the reference's own noise, from its (uncalibrated) standard error: what it adds to `rel`
    ref_rel = (ref.std_error[lit] / e0[lit]).mean() * np.sqrt(2 / np.pi)
    return dict(seconds=seconds, mean=float(rel.mean()), p95=float(np.quantile(rel, 0.95)),
                ref_noise=float(ref_rel), reference_directions=reference_directions,
                results=(ref, fast))


def bvh_build_time(rt, subdivisions: int = 8) -> tuple[int, float]:
    """(triangles, seconds) of building the BVH of an icosphere (8: 1.3 M triangles)."""
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    tris = np.asarray(ico.vertices)[np.asarray(ico.faces)]
    build_bvh(rt, tris[:1000])  # kernels built once
    return len(tris), build_bvh(rt, tris).seconds


COMMAND_SCENE = ("builtin:room", 512)
COMMAND_REPEATS = 5


def whole_command(rt, directions: int, bounces: int, sample_rays: int,
                  repeats: int = COMMAND_REPEATS) -> dict:
    """What the user waits for: `gi-bake bake builtin:room --resolution 512` from process start
    to exit, with its preview and with --no-preview, beside the bake's own time (report.json
    `seconds`) and its passes; the start-up of `gi-bake` alone (importing its command line);
    and embree on all cores tracing `directions` gather rays from every texel, on the bake's
    own rays. The three are measured in turn, `repeats` rounds, each the best of its rounds:
    this machine's load drifts over a minute, and a ratio of two moments would carry it. The
    runs after the first find the atlas and the surveys in the user-level stage cache
    (gi.bake.cache.shared_cache), as a user's second bake of a scene does; `cold` runs each
    find it empty (the kernel binaries still cached), as a scene's first bake does."""
    import os
    import tempfile

    from gi.core.runtime import cache_root

    from gi.output.folder import BakeFolder

    spec, res = COMMAND_SCENE
    result = bake(rt, load_builtin(spec), BakeSettings(resolution=res, directions=directions,
                                                       bounces=bounces))
    texels = len(result.samples.texel)
    start = [sys.executable, "-c", "import gi_entry; gi_entry._load_cli()"]
    out = dict(scene=spec, res=res, texels=texels, repeats=repeats, em_all=0.0,
               startup=min(_wall(start) for _ in range(repeats)))
    for _ in range(repeats):
        out["em_all"] = max(out["em_all"], ratio_to_embree(rt, result, sample_rays)[2])
        for mode, extra in (("preview", []), ("no_preview", ["--no-preview"]),
                            ("cold", ["--no-preview"])):
            with tempfile.TemporaryDirectory() as tmp:
                cmd = [*GI_BAKE, "bake", spec,
                       "--resolution", str(res), "--directions", str(directions),
                       "--bounces", str(bounces), "-o", f"{tmp}/bake", "--quiet", *extra]
                env = None
                if mode == "cold":  # an empty stage cache beside the same kernel binaries
                    (Path(tmp) / "gi").mkdir()
                    for part in ("kernels", "tables"):
                        (cache_root() / part).mkdir(parents=True, exist_ok=True)
                        (Path(tmp) / "gi" / part).symlink_to(cache_root() / part)
                    env = dict(os.environ, GI_CACHE_DIR=f"{tmp}/gi")
                wall = _wall(cmd, env)
                rep = BakeFolder(Path(tmp) / "bake").report()
            run = dict(wall=wall, bake=rep["seconds"],
                       passes={k: v["seconds"] for k, v in rep["passes"].items()})
            if mode not in out or wall < out[mode]["wall"]:
                out[mode] = run
    out["em_whole"] = texels * directions / (out["em_all"] * 1e6)
    return out


def _wall(cmd: list[str], env: dict | None = None) -> float:
    import subprocess

    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    return time.perf_counter() - t


def command_lines(c: dict, directions: int, bounces: int) -> list[str]:
    p, n, cold = c["preview"], c["no_preview"], c["cold"]
    passes = ", ".join(f"{k} {v:.2f}" for k, v in p["passes"].items() if v > 0)
    return [
        "## The whole command", "",
        f"`gi-bake bake {c['scene']} --resolution {c['res']} --directions {directions} "
        f"--bounces {bounces}` ({c['texels']:,} texels), timed from process start to exit "
        f"(the best of {c['repeats']}), beside the bake's own time (report.json `seconds`, from "
        "the scene loaded to the outputs written) and embree on all cores merely tracing "
        f"{directions} rays from every texel at its rate on the bake's own rays (the best of "
        f"{c['repeats']} x {REPEATS}), the three measured in turn in each of "
        f"{c['repeats']} rounds.", "",
        "| | start to exit, s | the bake's own, s | / embree all cores, whole |",
        "|---|---|---|---|",
        f"| with preview.png rendered | {p['wall']:.2f} | {p['bake']:.2f} | "
        f"{p['wall'] / c['em_whole']:.2f} |",
        f"| `--no-preview` | {n['wall']:.2f} | {n['bake']:.2f} | "
        f"{n['wall'] / c['em_whole']:.2f} |",
        f"| `--no-preview`, the scene's first bake (an empty user-level stage cache) | "
        f"{cold['wall']:.2f} | {cold['bake']:.2f} | {cold['wall'] / c['em_whole']:.2f} |",
        f"| embree, all cores, whole | {c['em_whole']:.2f} | | 1 |", "",
        f"Start-up (importing gi-bake's command line): {c['startup']:.2f} s. The passes of the "
        f"run with the preview, s: {passes}."]


def report(rt, rows, command: str, directions: int, bounces: int,
           build: tuple[int, float], big: dict | None, target: dict | None,
           cycles: dict | None, temple: dict | None = None,
           command_run: dict | None = None) -> str:
    lines = [
        "# Benchmark: the GI bake",
        "",
        f"Made by `{command}` on {rt.label} ({platform.machine()}); {directions} directions, "
        f"{bounces} bounces, and the table's rows again on each other OpenCL implementation "
        "this machine has. Times in seconds; the first bake of a run includes kernel builds. "
        "Each scene is baked twice: every texel gathered (`--indirect-spacing 1`), and with "
        "the planner's sparse gather (the default: a lattice of atlas side / 128, at most 8, "
        "refined by Ward's radius; docs/bake.md). 'same rays' traces a sample of the gather's "
        "own rays with gi's kernel (on the row's OpenCL, every core) and with embree (embreex) "
        "in this run: in one process (embreex's `run` is one thread), and on all cores as gi "
        "runs (a process a core, each with the scene, the rays split; timed from a common start "
        "to the last to "
        f"finish); each rate the best of {REPEATS} runs. 'embree, whole' is the time embree on "
        f"all cores takes to trace {directions} rays from every texel, at its rate on those "
        "rays: the issue's bar for the whole bake.",
        "",
        "| OpenCL | scene | atlas | texels | bake, dense | trace, dense | bounces, dense | "
        "gathered, sparse | bake, sparse | trace, sparse | bounces, sparse | same rays: gi "
        "Mrays/s | embree, 1 core | embree, all cores | gi / embree all cores | embree, whole | "
        "sparse bake / embree whole |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        d, s = r["dense"], r["sparse"]
        lines.append(
            f"| {r['opencl']} | {r['name']} | {r['res']}² | {r['texels']} | {d['total']:.2f} | "
            f"{d['trace_s']:.2f} | {d['bounces_s']:.2f} | {s['gathered']} | {s['total']:.2f} | "
            f"{s['trace_s']:.2f} | {s['bounces_s']:.2f} | {r['gi_mr']:.2f} | {r['em_mr']:.2f} | "
            f"{r['em_all']:.2f} | {r['gi_mr'] / r['em_all']:.2f} | {r['em_whole']:.2f} | "
            f"{s['total'] / r['em_whole']:.2f} |")
    if big:
        lines += ["", f"A million triangles: bench_atlas.py's city ({big['triangles']:,} "
                  f"triangles in 252 meshes, a 1024² atlas), {directions} gather rays a texel, "
                  f"the same rays: gi {big['gi_mr']:.2f} Mrays/s, embree {big['em_mr']:.2f} on "
                  f"one core and {big['em_all']:.2f} on all cores: **gi / embree all cores = "
                  f"{big['gi_mr'] / big['em_all']:.2f}** (target >= 0.7)."]
    if target:
        lines += ["", f"builtin:cornell 512², 64 directions, 16 light samples, sparse gather "
                  f"(auto), bounces to auto: **{target['seconds']:.2f} s**, mean texel error "
                  f"**{100 * target['mean']:.2f}%** (95th percentile "
                  f"{100 * target['p95']:.2f}%) against a bake of "
                  f"{target['reference_directions']} directions and light samples with every "
                  f"texel gathered (bounces to auto), whose own noise accounts for about "
                  f"{100 * target['ref_noise']:.2f}% of that."]
    if cycles:
        lines += cycles_lines(cycles)
    if temple:
        lines += ["", temple_line(temple)]
    if command_run:
        lines += ["", *command_lines(command_run, directions, bounces)]
    lines += ["", f"BVH build of a {build[0]:,}-triangle icosphere: {build[1]:.2f} s (binned SAH "
              "on the device, a level of the tree a launch; 8-wide collapse on the host)."]
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--resolutions", default="256,512")
    p.add_argument("--directions", type=int, default=256)
    p.add_argument("--bounces", type=int, default=3)
    p.add_argument("--sample-rays", type=int, default=2_000_000)
    p.add_argument("--reference-directions", type=int, default=1024,
                   help="the Cornell target's reference bake (0: no target row)")
    p.add_argument("--no-city", action="store_true",
                   help="leave out the million-triangle same-rays row (bench_atlas.py's city)")
    p.add_argument("--no-cycles", action="store_true",
                   help="leave out Blender Cycles' baseline (run where `blender` is installed)")
    p.add_argument("--temple-directions", type=int, default=128,
                   help="the whole bake of scripts/temple_scene.py at 2048² (0: leave it out)")
    p.add_argument("--only-command", action="store_true",
                   help="only the whole command's table (for docs/bench-command.md)")
    p.add_argument("--write")
    args = p.parse_args()
    # PoCL is gi's default; Intel's env, once loaded, lists its runtime first: pin PoCL for
    # this process and the commands it times, unless GI_DEVICE says otherwise or PoCL cannot
    # compile for this CPU (gi.core.runtime.cannot_compile)
    if any("portable" in d.platform.name.lower() and not cannot_compile(d)
           for d in list_devices()):
        os.environ.setdefault(DEVICE_ENV, "portable")
    if args.only_command:
        rt = get_runtime()
        c = whole_command(rt, args.directions, args.bounces, args.sample_rays)
        made = command_line("bench_bake.py", sys.argv[1:])
        head = ["# Benchmark: the whole command", "",
                f"Made by `{made}` on {rt.label} ({platform.machine()}).", ""]
        publish("\n".join(head + command_lines(c, args.directions, args.bounces)[2:]) + "\n",
                args.write)
        return
    res = [int(r) for r in args.resolutions.split(",")]
    rt, rows = run(res, args.directions, args.bounces, args.sample_rays)
    big = None if args.no_city else big_scene(rt, args.sample_rays, args.directions)
    target = target_bake(rt, args.reference_directions) if args.reference_directions else None
    cycles = None
    if target and not args.no_cycles:
        cycles = cycles_baseline(rt, *target["results"], target["seconds"])
    temple = temple_bake(args.temple_directions) if args.temple_directions else None
    command_run = whole_command(rt, args.directions, args.bounces, args.sample_rays)
    text = report(rt, rows, command_line("bench_bake.py", sys.argv[1:]), args.directions,
                  args.bounces, bvh_build_time(rt), big, target, cycles, temple, command_run)
    publish(text, args.write)


if __name__ == "__main__":
    main()
