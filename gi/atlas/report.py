"""What `gi-bake info` and `gi-bake atlas` tell and write about a scene's atlas."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gi.atlas.raster import Atlas, atlas_memory, overlapping_texels
from gi.atlas.seams import Seams
from gi.atlas.uv import DEFAULT_RESOLUTION, UVSettings, side_from_density
from gi.core.fileio import write_exr, write_json_atomic, write_png
from gi.scene.model import Scene


def scene_summary(scene: Scene, settings: UVSettings) -> list[str]:
    """Lines for `gi-bake info`: triangles, materials, lights, bounds, atlas estimate."""
    lo, hi = scene.bounds()
    static, dynamic = scene.static_meshes, scene.dynamic_meshes
    lines = [
        f"scene {scene.name}: {scene.triangle_count} triangles in {len(scene.meshes)} meshes "
        f"({sum(m.triangle_count for m in static)} static, "
        f"{sum(m.triangle_count for m in dynamic)} dynamic)",
        f"bounds {np.round(lo, 4).tolist()} .. {np.round(hi, 4).tolist()} "
        f"(size {scene.size:.4g} m)",
        f"materials {len(scene.materials)}: " + ", ".join(
            f"{m.name}{' (emits ' + str(np.round(m.emission, 3).tolist()) + ')' if m.emits else ''}"
            for m in scene.materials[:12]) + (" ..." if len(scene.materials) > 12 else ""),
    ]
    if scene.lights:
        lines.append(f"lights {len(scene.lights)}: " + ", ".join(
            f"{l.kind} {l.name!r} {l.intensity:g} {'lx' if l.kind == 'directional' else 'cd'}"
            for l in scene.lights))
    else:
        lines.append("lights: none")
    env = scene.environment
    lines.append(f"environment: {env.kind}" + (f" {env.map_path}" if env.map_path else ""))
    if len(scene.probes):
        lines.append(f"probes: {len(scene.probes)} requested")
    if static:
        side = (side_from_density(static, settings.texel_density)
                if settings.texel_density else settings.resolution or DEFAULT_RESOLUTION)
        lines.append(f"atlas: about {side}x{side} texels, {atlas_memory(side, side) / 2**20:.0f} "
                     "MiB to rasterise")
    lines += [f"warning: {w}" for w in scene.warnings]
    return lines


def atlas_record(atlas: Atlas, seams: Seams) -> dict:
    layout = atlas.layout
    return {
        "width": layout.width, "height": layout.height, "pages": layout.pages,
        "page_height": layout.page_height, "method": layout.method,
        "charts": layout.chart_count, "triangles": int(len(layout.face_ids)),
        "uv_utilization": round(layout.utilization(), 4),
        "texels_filled": atlas.texel_count,
        "texel_utilization": round(atlas.texel_count / (layout.width * layout.height), 4),
        "overlapping_texels": overlapping_texels(atlas),
        "seam_edges": len(seams),
        "unwrap_s": round(layout.seconds, 3), "rasterise_s": round(atlas.seconds, 3),
        "warnings": layout.warnings,
    }


def chart_image(atlas: Atlas) -> np.ndarray:
    """uint8 RGB: each chart a colour, shaded by the normal, gutters black."""
    chart = np.where(atlas.mask, atlas.layout.chart[np.maximum(atlas.triangle, 0)], -1)
    hue = (chart * 0.61803398875) % 1.0
    rgb = np.stack([np.abs(hue * 6 - 3) - 1, 2 - np.abs(hue * 6 - 2), 2 - np.abs(hue * 6 - 4)],
                   axis=-1).clip(0, 1)
    shade = 0.55 + 0.45 * np.abs(atlas.normal @ np.array([0.3, 0.8, 0.5]) / np.linalg.norm(
        [0.3, 0.8, 0.5]))
    img = 0.25 + 0.75 * rgb * shade[..., None]
    img[~atlas.mask] = 0
    return (255 * img).astype(np.uint8)


def write_atlas_outputs(atlas: Atlas, out: Path, suffix: str = "") -> list[Path]:
    files = []
    for name, plane in (("position", atlas.position), ("normal", atlas.normal),
                        ("albedo", atlas.albedo), ("emission", atlas.emission),
                        ("triangle", atlas.triangle.astype(np.float32)),
                        ("coverage", atlas.coverage)):
        path = out / f"{name}{suffix}.exr"
        write_exr(path, plane)
        files.append(path)
    path = out / f"charts{suffix}.png"
    write_png(path, chart_image(atlas))
    return files + [path]


def write_atlas_json(path: Path, scene: Scene, records: list[dict]) -> None:
    write_json_atomic(path, {"scene": scene.name, "atlases": records,
                             "warnings": scene.warnings})
