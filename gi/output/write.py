"""A bake's outputs in `-o DIR`, each written atomically (docs/bake.md):

lightmap.exr (E), direct.exr (E with bounces = 0), radiance.exr (Le + rho E / pi),
error.exr (relative standard error), albedo.exr, emission.exr and chart.exr (the atlas, for the
viewer's modes), alm_rgba.exr (the A_lm table for SH-lit objects), baked.glb,
baked_unlit.glb, texels.npz (for `gi-bake sample` and `gi-view`), dynamic.npz (the dynamic
meshes), report.json and preview.png.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from gi.atlas.raster import triangle_arrays
from gi.core.color import LUMINANCE
from gi.bake.pipeline import BakeResult
from gi.atlas.dilate import dilate
from gi.core.fileio import write_bytes_atomic, write_exr, write_json_atomic, write_png
from gi.scene.gltf_export import baked_glb
from gi.envmap.preview import tonemap
from gi.core.runtime import Runtime
from gi.probes.grid import PROBE_LMAX
from gi.sh.irradiance import alm_table_analytic, pack_rgba

ALM_SIZE = 64  # the A_lm normal map's side for SH-lit objects in the viewer


def relative_error(result: BakeResult) -> np.ndarray:
    lum = result.irradiance @ LUMINANCE
    return np.where(lum > 0, result.std_error / np.maximum(lum, 1e-30), 0.0)


def report(result: BakeResult, rt: Runtime, extra_timings: dict,
           post: dict | None = None) -> dict:
    t = result.timings
    rel = relative_error(result)
    rays_gather, rays_direct = result.rays["gather"], result.rays["direct"]
    layout = result.atlas.layout
    s = result.settings
    return {
        "scene": result.scene.name,
        "device": rt.label,
        "settings": {"resolution": [layout.width, layout.height],
                     "texel_density": s.texel_density, "directions": s.directions,
                     "bounces": s.bounces, "estimator": s.estimator,
                     "light_samples": s.light_samples, "seed": s.seed,
                     "tolerance": s.tolerance},
        "passes": {
            "atlas": {"ran": True, "seconds": round(t["atlas_s"], 4), "method": layout.method,
                      "charts": layout.chart_count, "texels": int(len(result.samples.texel))},
            "bvh": {"ran": True, "seconds": round(t["bvh_s"], 4)},
            "leak_guard": {"ran": "leak_guard_s" in t,
                           "seconds": round(t.get("leak_guard_s", 0.0), 4),
                           "rays": int(result.rays.get("leak_guard", 0))},
            "shadow_map": {"ran": "shadow_map_s" in t,
                           "seconds": round(t.get("shadow_map_s", 0.0), 4)},
            "direct": {"ran": True, "seconds": round(t["direct_s"], 4), "rays": rays_direct,
                       "lights": len(result.scene.lights)},
            "trace": {"ran": rays_gather > 0, "seconds": round(t["trace_s"], 4),
                      "rays": rays_gather,
                      "mrays_per_s": round(rays_gather / max(t["trace_s"], 1e-9) / 1e6, 3)},
            "bounces": {"ran": result.bounces_run > 0, "seconds": round(t["bounces_s"], 4),
                        "count": result.bounces_run, "converged": result.converged},
            "refine": {"ran": "refine_s" in t, "seconds": round(t.get("refine_s", 0.0), 4),
                       "rays": int(result.rays.get("refine", 0))},
            **{k: {"ran": True, "seconds": round(v, 4)} for k, v in extra_timings.items()},
        },
        "plan": result.plan.to_json() if result.plan is not None else None,
        "bake_key": getattr(result, "key", None),
        "reused": list(result.reused),
        "rays": int(sum(result.rays.values())),
        "camera": {"eye": [float(v) for v in result.scene.view()[0]],
                   "target": [float(v) for v in result.scene.view()[1]],
                   "exposure": exposure_for(result.radiance)},
        "error": {"relative_standard_error_mean": float(rel.mean()) if len(rel) else 0.0,
                  "relative_standard_error_p95": float(np.percentile(rel, 95)) if len(rel)
                  else 0.0},
        "adaptive": result.adaptive,
        "methods": {"shadows": s.shadows, "visibility": s.visibility,
                    "shadow_map": {"resolution": s.shadow_map_resolution, "bias": s.shadow_bias,
                                   "pcf": s.shadow_pcf} if s.shadows == "map" else None,
                    "peel": {"resolution": s.peel_resolution, "layers": s.peel_layers,
                             "overflow": result.peel_overflow}
                    if s.visibility == "peel" else None,
                    "leak_guard": {"rejected_texels": int(result.rejected.sum())}
                    if result.rejected is not None else None,
                    **(post or {})},
        "warnings": result.scene.warnings + layout.warnings,
    }


def glb_meshes(result: BakeResult, pos: np.ndarray, nrm: np.ndarray) -> list[dict]:
    """Unindexed triangles of each static mesh with its lightmap UVs (normalised); pos and nrm
    are the layout's triangle corners and normals (gi.atlas.triangle_arrays)."""
    scene, layout = result.scene, result.atlas.layout
    uv = layout.uv / [layout.width, layout.height]
    out = []
    for mesh_id in np.unique(layout.mesh_ids):
        sel = layout.mesh_ids == mesh_id
        mesh = scene.meshes[mesh_id]
        m = scene.materials[mesh.material]
        out.append({"name": mesh.name, "positions": pos[sel].reshape(-1, 3),
                    "normals": nrm[sel].reshape(-1, 3), "uv1": uv[sel].reshape(-1, 2),
                    "albedo": m.albedo, "emission": m.emission, "double_sided": m.double_sided})
    return out


def dynamic_meshes(scene) -> bytes:
    """The dynamic meshes as unindexed triangles, for the viewer to light with SH probes."""
    arrays = {"count": np.array(len(scene.dynamic_meshes))}
    for i, m in enumerate(scene.dynamic_meshes):
        mat = scene.materials[m.material]
        arrays[f"positions_{i}"] = m.positions[m.faces].reshape(-1, 3).astype(np.float32)
        arrays[f"normals_{i}"] = m.normals[m.faces].reshape(-1, 3).astype(np.float32)
        arrays[f"albedo_{i}"] = np.asarray(mat.albedo, np.float32)
        arrays[f"emission_{i}"] = np.asarray(mat.emission, np.float32)
        arrays[f"name_{i}"] = np.array(m.name)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def exposure_for(radiance: np.ndarray) -> float:
    level = float(np.mean(radiance @ LUMINANCE)) if len(radiance) else 0.0
    return 0.8 / level if level > 0 else 1.0


def render_preview(folder: Path, png: Path, size=(640, 480)) -> None:
    """Render a written bake folder with gi-view, headless, in a child process.

    A child process because OpenGL's software renderer (Mesa llvmpipe) and PoCL each bring
    their own LLVM, and the two in one process can crash.
    """
    import subprocess
    import sys

    cmd = [sys.executable, "-c", "import gi_entry; gi_entry.view()", str(folder),
           "--screenshot", str(png), "--size", f"{size[0]},{size[1]}"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        lines = (r.stderr or "").strip().splitlines()
        raise RuntimeError(lines[-1] if lines else f"exit status {r.returncode}")


def lightmap_images(rt: Runtime, result: BakeResult) -> tuple[dict[str, np.ndarray], dict]:
    """The atlas images of E (lightmap), its direct part and the radiance Le + rho E / pi,
    gutters dilated, then denoised and stitched as the settings ask; and what that did."""
    from gi.atlas.seams import find_seams, seam_jump, stitch

    s = result.settings
    mask = result.atlas.mask
    albedo = dilate(rt, result.atlas.albedo, mask, s.padding + 1)[0]
    emission = dilate(rt, result.atlas.emission, mask, s.padding + 1)[0]
    images = {"lightmap": result.image(result.irradiance, rt),
              "direct": result.image(result.direct, rt)}
    info: dict = {}
    if s.denoise:
        from gi.bake.denoise import denoise_lightmap

        chart = result.atlas.layout.chart[np.maximum(result.atlas.triangle, 0)]
        for name in images:
            images[name] = denoise_lightmap(rt, images[name], mask, chart, s.padding + 1)
        info["denoise"] = {"ran": True}
    if s.stitch:
        seams = find_seams(result.scene, result.atlas.layout)
        before = seam_jump(images["lightmap"], seams)
        for name in images:
            images[name] = stitch(images[name], seams)
        after = seam_jump(images["lightmap"], seams)
        scale = float(np.abs(result.irradiance).mean()) or 1.0
        smooth = seams.smooth
        info["seams"] = {"edges": len(seams), "smooth": int(smooth.sum()),
                         "jump_before": float(before[smooth].mean()) / scale if smooth.any()
                         else 0.0,
                         "jump_after": float(after[smooth].mean()) / scale if smooth.any()
                         else 0.0}
    images["radiance"] = emission + albedo * images["lightmap"] / np.pi
    images["albedo"], images["emission"] = albedo, emission
    return images, info


def write_bake_outputs(rt: Runtime, result: BakeResult, out: str | Path,
                       timings: dict | None = None, warn=None) -> list[Path]:
    import time

    out = Path(out)
    t0 = time.perf_counter()
    images, post = lightmap_images(rt, result)
    lightmap, radiance = images["lightmap"], images["radiance"]
    files = {"lightmap.exr": lightmap, "direct.exr": images["direct"],
             "radiance.exr": radiance, "error.exr": result.image(relative_error(result), rt)}
    mask = result.atlas.mask
    chart = np.where(mask, result.atlas.layout.chart[np.maximum(result.atlas.triangle, 0)], -1)
    files["albedo.exr"], files["emission.exr"] = images["albedo"], images["emission"]
    files["chart.exr"] = chart.astype(np.float32)
    files["alm_rgba.exr"] = pack_rgba(alm_table_analytic(rt, ALM_SIZE, PROBE_LMAX), ALM_SIZE)
    written = []
    for name, img in files.items():
        write_exr(out / name, img)
        written.append(out / name)
    exposure = exposure_for(result.radiance)
    radiance8 = tonemap(radiance, exposure)
    layout = result.atlas.layout
    pos, nrm, _ = triangle_arrays(result.scene, layout)
    meshes = glb_meshes(result, pos, nrm)
    for name, unlit in (("baked.glb", False), ("baked_unlit.glb", True)):
        write_bytes_atomic(out / name, baked_glb(meshes, lightmap, radiance8, unlit))
        written.append(out / name)
    buf = io.BytesIO()
    np.savez_compressed(buf, texel=result.samples.texel, position=result.samples.position,
                        width=layout.width, height=layout.height,
                        triangle=result.atlas.triangle.ravel()[result.samples.texel],
                        tri_uv=layout.uv.astype(np.float32), tri_pos=pos.astype(np.float32),
                        rejected=result.rejected if result.rejected is not None
                        else np.zeros(len(result.samples.texel), bool))
    write_bytes_atomic(out / "texels.npz", buf.getvalue())
    written.append(out / "texels.npz")
    write_bytes_atomic(out / "dynamic.npz", dynamic_meshes(result.scene))
    written.append(out / "dynamic.npz")
    t1 = time.perf_counter()
    extra = dict(timings or {})
    extra["outputs"] = t1 - t0
    write_json_atomic(out / "report.json", report(result, rt, extra, post))  # the viewer reads it
    try:
        render_preview(out, out / "preview.png")
    except Exception as err:  # no EGL: show the radiance atlas instead of a rendered view
        if warn:
            warn(f"no OpenGL for the preview ({err}): preview.png shows the lightmap atlas")
        write_png(out / "preview.png", radiance8)
    extra["preview"] = time.perf_counter() - t1
    write_json_atomic(out / "report.json", report(result, rt, extra, post))
    return written + [out / "preview.png", out / "report.json"]
