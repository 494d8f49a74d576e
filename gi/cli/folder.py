"""The commands that read a finished bake folder: `inspect` (pyvista), `sample` and `web`."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from gi.cli.console import info, warn
from gi.core.errors import SettingError
from gi.output.folder import BakeFolder
from gi.output.inspect import SHOW, inspect_bake
from gi.output.sample import HEADER, OFF_SURFACE_TEXELS, sample_points
from gi.output.web import export_site, serve


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.split(","))
        if w < 16 or h < 16 or w > 8192 or h > 8192:
            raise ValueError
    except ValueError:
        raise SettingError("size", text, "WIDTH,HEIGHT in pixels, 16..8192 each") from None
    return w, h


def cmd_inspect(args: argparse.Namespace) -> int:
    out = inspect_bake(Path(args.folder), args.show, args.screenshot, parse_size(args.size))
    if out is not None:
        info(f"wrote {out.resolve()}")
    return 0


def cmd_sample(args: argparse.Namespace) -> int:
    folder = BakeFolder(args.folder)
    rows, got, lines = sample_points(folder, Path(args.points))
    normals = rows.shape[1] == 9
    if normals and not got.for_normals:
        warn(f"{folder.path} has no directional lightmap (bake it with --directional sh): E is "
             "for the surface's own normal, not the normals given")
    print(",".join((HEADER if normals else HEADER[:3]) + ("E_r", "E_g", "E_b")))
    for row in rows:
        print(",".join(f"{v:.6g}" for v in row))
    gap = got.off_surface
    far = np.flatnonzero(gap > OFF_SURFACE_TEXELS)
    if len(far):
        warn(f"{len(far)} of {len(rows)} points lie off every baked surface (the first, "
             f"line {lines[far[0]]}, {gap[far[0]]:.3g} texels from the nearest): their E is that "
             "surface's")
    return 0


def cmd_web(args: argparse.Namespace) -> int:
    bake = Path(args.folder)
    site = Path(args.output) if args.output else bake.with_name(f"{bake.resolve().name}-web")
    if not args.output:
        info(f"no -o given: writing into {site.resolve()}")
    if not 0 <= args.port <= 65535:
        raise SettingError("port", str(args.port), "0..65535 (0: any free port)")
    export_site(bake, site)
    info(f"wrote {site.resolve()} (index.html, baked.glb, three.js): any static server shows it")
    if args.serve:
        serve(site, args.port, ready=lambda url: print(f"serving {site.resolve()} at {url} "
                                                       "(Ctrl-C stops)", flush=True))
    return 0


def add_commands(sub) -> None:
    p = sub.add_parser("inspect", help="the baked meshes in 3D coloured by irradiance, error, "
                       "variance, charts, probes or the leak guard's rejected texels (pyvista)")
    p.add_argument("folder", help="a folder written by gi-bake bake")
    p.add_argument("--show", default="error", choices=list(SHOW))
    p.add_argument("--screenshot", default=None, metavar="OUT.png",
                   help="render off-screen to a PNG instead of opening a window")
    p.add_argument("--size", default="960,720", help="window or image size WIDTH,HEIGHT")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("sample", help="baked irradiance at points (CSV x,y,z in, CSV out), for "
                       "given normals too (x,y,z,nx,ny,nz) from a directional bake")
    p.add_argument("folder", help="a folder written by gi-bake bake")
    p.add_argument("--points", required=True, help="CSV with columns x,y,z, or x,y,z,nx,ny,nz "
                   "for E at those normals (--directional sh or monosh bakes)")
    p.set_defaults(func=cmd_sample)

    p = sub.add_parser("web", help="the bake as a static web page (three.js, offline): static "
                       "meshes from the lightmap, dynamic ones from the probes, gi-view's modes")
    p.add_argument("folder", help="a folder written by gi-bake bake")
    p.add_argument("-o", "--output", default=None, metavar="SITE",
                   help="the site folder (default: FOLDER-web beside the bake)")
    p.add_argument("--serve", action="store_true",
                   help="then serve the site on localhost and print its URL")
    p.add_argument("--port", type=int, default=8000, help="the port --serve listens on")
    p.set_defaults(func=cmd_web)
