#!/usr/bin/env python
"""Benchmark: lightmap UVs and atlas rasterisation, from the Cornell box to 1M triangles.

For each scene: the unwrap time (xatlas, or past gi.atlas.uv.XATLAS_MAX_TRIANGLES charts made
mesh by mesh in pieces and packed together), the rasteriser time, atlas size and pages, charts
and where the texels go, up to a scene of a million triangles in 252 meshes (`city_scene`),
which is also baked whole at 1024², and the temple compound of scripts/temple_scene.py (107k
triangles, 58 materials, cut-outs) at 2048². Times are per stage in this run; the ratio
column compares the rasteriser's throughput (triangles per second) with the Cornell box's in
the same run.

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

from gi.atlas.raster import overlapping_texels, rasterize  # noqa: E402
from gi.atlas.charts import PIECE_TRIANGLES  # noqa: E402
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


def city_scene(rooms_per_side: int = 6, seed: int = 0) -> Scene:
    """About a million triangles in many objects: rooms_per_side^2 rooms (boxes with their
    walls subdivided into quads, open to the sky above, lit by a sun) on a floor, each holding
    trimesh primitives: icospheres, capsules, cylinders, tori-free boxes."""
    import trimesh

    from gi.scene.model import Environment, Light

    rng = np.random.default_rng(seed)
    meshes = []

    def add(mesh, name: str, material: int) -> None:
        v = np.asarray(mesh.vertices, float)
        f = np.asarray(mesh.faces, np.int64)
        n = np.asarray(mesh.vertex_normals, float)
        meshes.append(Mesh(name, v, f, n, material))

    for i in range(rooms_per_side):
        for j in range(rooms_per_side):
            x, z = 6.0 * i, 6.0 * j
            room = trimesh.creation.box(extents=(5, 3, 5))
            for _ in range(5):  # 2 x 4^5 quads a wall: ~12k triangles a room
                room = room.subdivide()
            room.apply_translation((x, 1.5, z))
            room.update_faces(room.face_normals[:, 1] < 0.99)  # no ceiling: the sun comes in
            room.remove_unreferenced_vertices()
            room.invert()  # seen from inside
            add(room, f"room-{i}-{j}", 0)
            for k in range(6):
                kind = rng.integers(0, 3)
                if kind == 0:
                    prim = trimesh.creation.icosphere(subdivisions=4, radius=0.4)
                elif kind == 1:
                    prim = trimesh.creation.capsule(height=0.8, radius=0.3, count=[48, 48])
                else:
                    prim = trimesh.creation.cylinder(radius=0.35, height=1.0, sections=256)
                px, pz = rng.uniform(-1.8, 1.8, 2)
                prim.apply_translation((x + px, 0.5, z + pz))
                add(prim, f"object-{i}-{j}-{k}", 1)
    d = np.array([0.3, -1.0, 0.2]) / np.linalg.norm([0.3, -1.0, 0.2])
    sun = Light(kind="directional", color=np.ones(3), intensity=3.0, position=np.zeros(3),
                direction=d, name="sun")
    return Scene("city", meshes, [Material("wall", np.full(3, 0.7), np.zeros(3)),
                                  Material("object", np.array([0.6, 0.4, 0.3]), np.zeros(3))],
                 lights=[sun], environment=Environment(kind="constant",
                                                       color=np.array([0.4, 0.5, 0.7])))


def texel_shares(atlas) -> tuple[float, float, float]:
    """Where an atlas's texels go: (covered by a triangle, gutter within `padding` of a chart
    (kept empty so bilinear taps and dilation stay in their chart), free: the rest)."""
    from scipy.ndimage import binary_dilation

    mask = atlas.mask
    gutter = binary_dilation(mask, np.ones((3, 3), bool), iterations=UVSettings().padding)
    n = mask.size
    return mask.sum() / n, (gutter & ~mask).sum() / n, (~gutter).sum() / n


def run(scenes, resolution: int):
    rt = get_runtime()
    rows = []
    for scene, res in scenes:
        resolution_here = res or resolution
        tris = sum(m.triangle_count for m in scene.static_meshes)
        t0 = time.perf_counter()
        layout = lightmap_layouts(scene, UVSettings(resolution=resolution_here))[0]
        t1 = time.perf_counter()
        rasterize(rt, scene, layout)  # warm: builds the kernels once
        t2 = time.perf_counter()
        atlas = rasterize(rt, scene, layout)
        t3 = time.perf_counter()
        used, gutter, free = texel_shares(atlas)
        rows.append(dict(name=scene.name, tris=tris, meshes=len(scene.static_meshes),
                         method=layout.method, pages=layout.pages,
                         size=f"{layout.width}x{layout.page_height}", charts=layout.chart_count,
                         used=used, gutter=gutter, free=free,
                         overlap=overlapping_texels(atlas), unwrap=t1 - t0, raster=t3 - t2))
        print(f"{scene.name}: {tris} triangles, unwrap {t1 - t0:.2f} s ({layout.method}), "
              f"rasterise {t3 - t2:.2f} s, {100 * used:.0f}% used", file=sys.stderr)
    return rt, rows


def report(rt, rows, command: str) -> str:
    base = rows[0]
    lines = [
        "# Benchmark: lightmap UVs and atlas rasterisation",
        "",
        f"Made by `{command}` on {rt.label} ({platform.machine()}). xatlas unwraps up to "
        f"{XATLAS_MAX_TRIANGLES} triangles an atlas in one chart search; past that every mesh "
        f"is charted by xatlas in pieces of up to {PIECE_TRIANGLES} triangles (in parallel "
        "processes, once per distinct shape: moved copies share it) and all the charts of all "
        "the meshes are packed together by xatlas's packer (gi/atlas/uv.py's large_layout). "
        "Where the texels go: 'used' are covered by a triangle, 'gutter' lie within the "
        "padding (2 texels) of a chart and are kept empty so that bilinear taps and the "
        "dilation stay in their chart, 'free' is the rest (between charts that do not nest, "
        "and above the last shelf of charts). Rasterise = both kernel passes, the orphan "
        "repair, the read-back and the textures.",
        "",
        "| scene | triangles | meshes | unwrap | atlas | pages | charts | used | gutter | free "
        "| texels covered twice | unwrap s | rasterise s | rasterise tris/s vs cornell |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ratio = (r["tris"] / r["raster"]) / (base["tris"] / base["raster"])
        lines.append(f"| {r['name']} | {r['tris']} | {r['meshes']} | {r['method']} | "
                     f"{r['size']} | {r['pages']} | {r['charts']} | {100 * r['used']:.0f}% | "
                     f"{100 * r['gutter']:.0f}% | {100 * r['free']:.0f}% | {r['overlap']} | "
                     f"{r['unwrap']:.2f} | {r['raster']:.2f} | {ratio:.1f}x |")
    return "\n".join(lines) + "\n"


def temple() -> Scene:
    """The temple compound (scripts/temple_scene.py), written as a .glb by trimesh's exporter
    and read back through gi's glTF reader, as a user's file would be."""
    import tempfile

    from gi.scene.file import load_scene
    from temple_scene import write

    folder = Path(tempfile.mkdtemp(prefix="gi-temple-"))
    return load_scene(write(folder))


def temple_bake(directions: int) -> dict:
    """The whole command on the temple compound (scripts/temple_scene.py: 107k triangles, 58
    materials, cut-outs), a sun and a sky, at 2048²: from process start to exit, beside its
    passes (report.json), and the atlas's texels used."""
    import subprocess
    import tempfile

    from temple_scene import write

    from gi.output.folder import BakeFolder

    folder = Path(tempfile.mkdtemp(prefix="gi-temple-"))
    scene = write(folder / "scene")
    out = folder / "bake"
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gi", "bake", str(scene), "-o", str(out),
                    "--resolution", "2048", "--directions", str(directions)], check=True,
                   capture_output=True)
    seconds = time.perf_counter() - t
    rep = BakeFolder(out).report()
    texels = rep["passes"]["atlas"]["texels"]
    return dict(seconds=seconds, passes={k: v["seconds"] for k, v in rep["passes"].items()
                                         if v.get("ran")},
                texels=texels, used=texels / 2048 ** 2, charts=rep["passes"]["atlas"]["charts"],
                directions=directions)


def temple_line(t: dict) -> str:
    return (f"The temple compound (`scripts/temple_scene.py`: 106,648 triangles in 292 meshes, "
            f"58 materials, cut-out leaves and grilles; a sun and a sky) at 2048², "
            f"{t['directions']} directions: the whole `gi-bake bake` command from start to exit "
            f"**{t['seconds']:.1f} s**; its atlas {t['charts']:,} charts, {t['texels']:,} "
            f"texels used ({100 * t['used']:.0f}%). The passes: "
            + ", ".join(f"{k.replace('_', ' ')} {v:.1f} s" for k, v in t["passes"].items())
            + ".")


def city_bake(rt, scene: Scene, directions: int) -> str:
    """The whole bake of the many-object scene at 1024^2: its time by pass."""
    from gi.bake import BakeSettings, bake

    t = time.perf_counter()
    r = bake(rt, scene, BakeSettings(resolution=1024, directions=directions))
    total = time.perf_counter() - t
    tm = r.timings
    gathered = len(r.interpolation.points) if r.interpolation is not None else len(r.irradiance)
    return ("\n" + f"The whole bake of `{scene.name}` ({sum(m.triangle_count for m in scene.meshes):,}"
            f" triangles in {len(scene.meshes)} meshes) at 1024², {directions} directions, "
            f"bounces to auto ({r.bounces_run} run), a sun and a sky: **{total:.0f} s** — "
            + ", ".join(f"{k[:-2].replace('_', ' ')} {v:.1f} s" for k, v in tm.items())
            + f"; {len(r.samples.texel):,} texels, the gather at {gathered:,} of them, "
            f"{r.rays['gather'] / max(tm['trace_s'], 1e-9) / 1e6:.2f} Mrays/s in the trace.\n")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--resolution", type=int, default=512)
    p.add_argument("--big", type=int, default=8, help="icosphere subdivisions of the big mesh "
                   "(8: 1.3M triangles)")
    p.add_argument("--bake-directions", type=int, default=256,
                   help="bake the million-triangle scene at 1024^2 with this many directions "
                   "(0: no bake)")
    p.add_argument("--temple-directions", type=int, default=128,
                   help="the whole bake of scripts/temple_scene.py at 2048² (0: none)")
    p.add_argument("--write")
    args = p.parse_args()
    city = city_scene()
    scenes = [(load_builtin("builtin:cornell"), None), (load_builtin("builtin:room"), None),
              (sphere_scene(6), None), (sphere_scene(args.big), None), (city, 1024),
              (temple(), 2048)]
    rt, rows = run(scenes, args.resolution)
    command = command_line("bench_atlas.py", sys.argv[1:])
    text = report(rt, rows, command)
    if args.bake_directions:
        text += city_bake(rt, city, args.bake_directions)
    if args.temple_directions:
        text += "\n" + temple_line(temple_bake(args.temple_directions)) + "\n"
    publish(text, args.write)


if __name__ == "__main__":
    main()
