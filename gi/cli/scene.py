"""The scene commands: `info` (what a scene holds) and `atlas` (its lightmap UVs and
position/normal atlases, paper §6.1)."""

from __future__ import annotations

import argparse

from gi.atlas.raster import build_atlases, triangle_arrays
from gi.atlas.report import atlas_record, scene_summary, write_atlas_json, write_atlas_outputs
from gi.atlas.seams import find_seams
from gi.cli.bake import load, output_folder
from gi.cli.console import info, warn
from gi.cli.options import add_atlas_options, allow_outside, uv_settings
from gi.core.runtime import get_runtime
from gi.scene.file import load_scene


def cmd_info(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene, allow_outside(args))  # its warnings are part of the summary
    for line in scene_summary(scene, uv_settings(args, scene)):
        print(line)
    return 0


def cmd_atlas(args: argparse.Namespace) -> int:
    scene = load(args.scene, args)
    settings = uv_settings(args, scene)
    rt = get_runtime(args.device)
    out = output_folder(args, args.scene, "atlas")
    atlases = build_atlases(rt, scene, settings)
    records = []
    for i, atlas in enumerate(atlases):
        layout = atlas.layout
        for w in layout.warnings:
            warn(w)
        pos, nrm, _ = triangle_arrays(scene, layout)
        seams = find_seams(pos, nrm, layout, scene.size)
        record = atlas_record(atlas, seams)
        if record["overlapping_texels"]:
            warn(f"atlas {i}: {record['overlapping_texels']} texels are covered twice "
                 "(overlapping UVs)")
        suffix = f"_{i}" if len(atlases) > 1 else ""
        write_atlas_outputs(atlas, out, suffix)
        records.append(record)
        pages = f" on {layout.pages} pages" if layout.pages > 1 else ""
        info(f"atlas{suffix or ''}: {layout.width}x{layout.page_height}{pages}, "
             f"{record['charts']} charts, "
             f"{100 * record['texel_utilization']:.0f}% of texels used, {len(seams)} seam "
             f"edges; unwrap {layout.seconds:.2f} s ({layout.method}), rasterise "
             f"{atlas.seconds:.2f} s")
    write_atlas_json(out / "atlas.json", scene, records)
    info(f"wrote the atlases to {out.resolve()} (charts.png shows the charts)")
    return 0


def add_commands(sub) -> None:
    p = sub.add_parser("info", help="what a scene holds and what its atlas will need")
    add_atlas_options(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("atlas", help="lightmap UVs and the position/normal/... atlases")
    add_atlas_options(p)
    p.add_argument("-o", "--output", default=None,
                   help="output folder (default: SCENE-atlas, named after the scene)")
    p.set_defaults(func=cmd_atlas)
