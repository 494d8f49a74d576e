#!/usr/bin/env python
"""Benchmark: lightmap UVs and atlas rasterisation, from the Cornell box to 1M triangles.

For each scene: the unwrap time (xatlas, or the triangle-pair fallback past
gi.atlas.uv.XATLAS_MAX_TRIANGLES), the rasteriser time, atlas size, charts and utilisation.
Times are per stage in this run; the ratio column compares each stage's throughput
(triangles per second) with the Cornell box's in the same run.

    .venv/bin/python scripts/bench_atlas.py --write docs/bench-atlas.md
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchlib import command_line, publish  # noqa: E402

from gi.atlas.raster import rasterize  # noqa: E402
from gi.atlas.uv import XATLAS_MAX_TRIANGLES, UVSettings, lightmap_layouts  # noqa: E402
from gi.core.runtime import get_runtime  # noqa: E402
from gi.scene.builtin import load_builtin  # noqa: E402
from gi.scene.model import Material, Mesh, Scene  # noqa: E402


def sphere_scene(subdivisions: int) -> Scene:
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.asarray(ico.vertices, float)
    mesh = Mesh("sphere", v, np.asarray(ico.faces, np.int64), v.copy(), 0)
    return Scene(f"icosphere-{len(ico.faces)}", [mesh], [Material("g", np.full(3, .5),
                                                                  np.zeros(3))])


def run(scenes, resolution: int):
    rt = get_runtime()
    rows = []
    for scene in scenes:
        tris = sum(m.triangle_count for m in scene.static_meshes)
        t0 = time.perf_counter()
        layout = lightmap_layouts(scene, UVSettings(resolution=resolution))[0]
        t1 = time.perf_counter()
        rasterize(rt, scene, layout)  # warm: builds the kernels once
        t2 = time.perf_counter()
        atlas = rasterize(rt, scene, layout)
        t3 = time.perf_counter()
        rows.append(dict(name=scene.name, tris=tris, method=layout.method,
                         size=f"{layout.width}x{layout.height}", charts=layout.chart_count,
                         util=atlas.texel_count / (layout.width * layout.height),
                         unwrap=t1 - t0, raster=t3 - t2))
        print(f"{scene.name}: {tris} triangles, unwrap {t1 - t0:.2f} s ({layout.method}), "
              f"rasterise {t3 - t2:.2f} s", file=sys.stderr)
        del t2
    return rt, rows


def report(rt, rows, command: str) -> str:
    base = rows[0]
    lines = [
        "# Benchmark: lightmap UVs and atlas rasterisation",
        "",
        f"Made by `{command}` on {rt.label} ({platform.machine()}). xatlas unwraps up to "
        f"{XATLAS_MAX_TRIANGLES} triangles an atlas; larger ones take the triangle-pair "
        "fallback. Rasterise = both kernel passes, the orphan repair and the read-back.",
        "",
        "| scene | triangles | unwrap | atlas | charts | texels used | unwrap s | rasterise s "
        "| rasterise tris/s vs cornell |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ratio = (r["tris"] / r["raster"]) / (base["tris"] / base["raster"])
        lines.append(f"| {r['name']} | {r['tris']} | {r['method']} | {r['size']} | "
                     f"{r['charts']} | {100 * r['util']:.0f}% | {r['unwrap']:.2f} | "
                     f"{r['raster']:.2f} | {ratio:.1f}x |")
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--resolution", type=int, default=512)
    p.add_argument("--big", type=int, default=8, help="icosphere subdivisions of the big mesh "
                   "(8: 1.3M triangles)")
    p.add_argument("--write")
    args = p.parse_args()
    scenes = [load_builtin("builtin:cornell"), load_builtin("builtin:room"),
              sphere_scene(6), sphere_scene(args.big)]
    rt, rows = run(scenes, args.resolution)
    command = command_line("bench_atlas.py", sys.argv[1:])
    text = report(rt, rows, command)
    publish(text, args.write)


if __name__ == "__main__":
    main()
