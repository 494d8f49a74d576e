#!/usr/bin/env python
"""Benchmark: SH probe updates in `builtin:room` (the paper's §5.3 setting).

One update = capture a 2 x 128^2 dual-paraboloid map by ray casting the static scene, project
it to L_lm at lmax 2, read back the (lmax+1)^2 x 3 floats the viewer uses as uniforms. Also a
batch of 64 probes. The reference, in the same run, is the same capture on the host: numpy
directions, embree (embreex) rays, numpy radiance lookup and a float64 table projection.

    .venv/bin/python scripts/bench_probes.py --write docs/bench-probes.md
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchlib import command_line, median_time, publish  # noqa: E402

from gi.atlas.raster import triangle_arrays  # noqa: E402
from gi.bake import BakeSettings, bake  # noqa: E402
from gi.core.runtime import get_runtime  # noqa: E402
from gi.envmap.environment import environment_texels  # noqa: E402
from gi.envmap.layout import Layout, directions, solid_angles  # noqa: E402
from gi.probes.capture import Capturer  # noqa: E402
from gi.scene.builtin import load_builtin  # noqa: E402
from gi.sh.basis import basis_f64  # noqa: E402


def host_capture(result, radiance_img, position, layout, table):
    """The same capture and projection on the host (embree rays, numpy everything else)."""
    import embreex.rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    tris, _, _ = triangle_arrays(result.scene, result.atlas.layout)
    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, tris.astype(np.float32))
    d = directions(layout).astype(np.float32)
    org = np.tile(np.asarray(position, np.float32), (len(d), 1))
    uv = result.atlas.layout.uv
    h, w = radiance_img.shape[:2]

    sky = environment_texels(result.scene.environment, layout)  # what a miss sees
    face = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    two_sided = result.two_sided.astype(bool)

    def run():
        res = scene.run(org, d, output=1)
        hit = res["geomID"] >= 0
        texels = sky.copy()
        front = np.zeros(len(d), bool)
        front[hit] = (np.einsum("ij,ij->i", face[res["primID"][hit]], d[hit]) < 0) | \
            two_sided[res["primID"][hit]]
        texels[hit & ~front] = 0.0  # the back of a one-sided surface: black, as the kernel
        hit &= front
        prim = res["primID"][hit]
        bu, bv = res["u"][hit], res["v"][hit]
        p = uv[prim, 0] * (1 - bu - bv)[:, None] + uv[prim, 1] * bu[:, None] + \
            uv[prim, 2] * bv[:, None]
        x = np.clip(p[:, 0].astype(int), 0, w - 1)
        y = np.clip(p[:, 1].astype(int), 0, h - 1)
        texels[hit] = radiance_img[y, x]
        return table @ texels

    return run


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--repeat", type=int, default=50)
    p.add_argument("--write")
    args = p.parse_args()
    rt = get_runtime()
    result = bake(rt, load_builtin("builtin:room"),
                  BakeSettings(resolution=256, directions=64, bounces=2))
    radiance = result.image(result.radiance, rt)
    cap = Capturer(rt, result.bvh, result.atlas.layout.uv, result.two_sided, radiance,
                   result.scene.environment, args.size, 2)
    vase = result.scene.dynamic_meshes[0]
    centre = (vase.positions.min(0) + vase.positions.max(0)) / 2
    t_update = median_time(lambda: cap.capture([centre]), args.repeat)
    rng = np.random.default_rng(0)
    lo, hi = np.array([0.3, 0.3, 0.3]), np.array([5.7, 2.5, 4.7])
    batch = lo + rng.random((args.batch, 3)) * (hi - lo)
    t0 = time.perf_counter()
    cap.capture(batch)
    t_batch = time.perf_counter() - t0
    layout = Layout("paraboloid", args.size)
    table = basis_f64(directions(layout), 2).T * solid_angles(layout)
    ref = host_capture(result, radiance, centre, layout, table)
    t_ref = median_time(ref, max(3, args.repeat // 10))
    got = cap.capture([centre]).coeffs[0]
    agree = np.abs(got - ref()).max() / np.abs(ref()).max()
    text = "\n".join([
        "# Benchmark: SH probe updates",
        "",
        f"Made by `{command_line('bench_probes.py', sys.argv[1:])}` on {rt.label} "
        f"({platform.machine()}): `builtin:room` baked at 256², probes of 2 × {args.size}² "
        "texels projected at lmax 2.",
        "",
        "| what | time | rate | vs host reference |",
        "|---|---|---|---|",
        f"| one probe update (capture, projection, read-back) | {1e3 * t_update:.2f} ms | "
        f"{1 / t_update:.0f} updates/s | {t_ref / t_update:.1f}x |",
        f"| a batch of {args.batch} probes | {t_batch:.3f} s | {args.batch / t_batch:.0f} "
        f"probes/s | {t_ref * args.batch / t_batch:.1f}x |",
        f"| host reference (embree rays, numpy lookup and projection) | {1e3 * t_ref:.2f} ms | "
        f"{1 / t_ref:.0f} updates/s | 1.0x |",
        "",
        f"The two captures agree to {agree:.1e} of the largest coefficient (where the two ray "
        "casters' hit points fall in neighbouring lightmap texels). The paper showed ~18 "
        "frames/s on a GeForce 6800.",
        "",
    ])
    publish(text, args.write)


if __name__ == "__main__":
    main()
