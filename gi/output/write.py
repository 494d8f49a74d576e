"""A bake's outputs: from a BakeResult to the images, glTF, report and preview that
gi.output.folder.BakeFolder writes (its docstring lists the files).

The images are the bake's final ones (`BakeResult.lightmaps`, made by gi.bake.post: dilated,
denoised and stitched as the settings ask); this module only encodes and writes them.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from gi import __version__
from gi.bake.post import Lightmaps, error_summary
from gi.bake.result import BakeResult
from gi.core.runtime import Runtime
from gi.envmap.preview import tonemap
from gi.core.fileio import fits_half
from gi.output.folder import (PROBES, SH_IMAGE, VIEWED, BakeFolder, DynamicMesh, Texels, sh_pixels,
                              writing_bake)
from gi.output.preview import PreviewRender
from gi.probes.grid import PROBE_LMAX, ProbeSet
from gi.scene.gltf_export import Primitive, baked_glb, unlit_glb
from gi.scene.rgbm import coefficient_texture, lightmap_texture
from gi.scene.model import Scene
from gi.sh.irradiance import alm_table_analytic, pack_rgba
from gi.sh.lightmap import coefficient_groups

ALM_SIZE = 64  # the A_lm normal map's side for SH-lit objects in the viewer


def variance_share(result: BakeResult) -> dict[str, float]:
    """How much of the texels' variance (summed) comes from the light samples, the gather and
    what the bounces carry of the gather's noise (gi.bake.calibrate)."""
    cal = result.calibration
    parts = {"direct": cal.lights * result.var_lights, "gather": cal.gather * result.var_gather,
             "bounces": np.broadcast_to(result.var_bounces, result.var_lights.shape)}
    total = float(sum(float(np.sum(v)) for v in parts.values()))
    return {k: round(float(np.sum(v)) / total, 4) if total > 0 else 0.0
            for k, v in parts.items()}


# passes that run beside another, inside its time: the probes are captured while the outputs
# are written (write_bake_outputs)
BESIDE = {"probes": "outputs"}


def report(result: BakeResult, rt: Runtime, extra_timings: dict) -> dict:
    """report.json. Its `outputs` pass is the post stage's time and the writing's (the schema
    of the time when the post-processes ran as the outputs were written), the probes' capture
    beside the writing included (BESIDE): `seconds` counts each moment once."""
    t = {k: v for k, v in result.timings.items() if k != "post_s"}  # counted in outputs
    lightmaps = final_images(result)
    rays_gather, rays_direct = result.rays["gather"], result.rays["direct"]
    layout = result.atlas.layout
    s = result.settings
    regathered = 0 if result.regathered is None else int(len(result.regathered))
    seconds = [v for k, v in t.items() if k.endswith("_s")] + [
        v for k, v in extra_timings.items() if BESIDE.get(k) not in extra_timings]
    return {
        "scene": result.scene.name,
        "gi_version": __version__,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "seconds": round(float(sum(seconds)), 3),  # every pass below, and writing the outputs
        "device": rt.label,
        "settings": {"resolution": [layout.width, layout.height // layout.pages],
                     **({"pages": layout.pages} if layout.pages > 1 else {}),
                     "texel_density": s.texel_density, "directions": s.directions,
                     "bounces": s.bounces, "estimator": s.estimator,
                     "light_samples": result.job.light_samples, "seed": s.seed,
                     "tolerance": s.tolerance, "indirect_spacing": s.indirect_spacing},
        "passes": {
            "atlas": {"ran": True, "seconds": round(t["atlas_s"], 4), "method": layout.method,
                      "charts": layout.chart_count, "texels": int(len(result.samples.texel))},
            "bvh": {"ran": True, "seconds": round(t["bvh_s"], 4)},
            "leak_guard": {"ran": "leak_guard_s" in t,
                           "seconds": round(t.get("leak_guard_s", 0.0), 4),
                           "rays": int(result.rays.get("leak_guard", 0))},
            # gi.bake.sparse: the gather points and the blend's weights
            "sparse": {"ran": "sparse_s" in t, "seconds": round(t.get("sparse_s", 0.0), 4)},
            "shadow_map": {"ran": "shadow_map_s" in t,
                           "seconds": round(t.get("shadow_map_s", 0.0), 4)},
            "direct": {"ran": True, "seconds": round(t["direct_s"], 4), "rays": rays_direct,
                       "lights": len(result.scene.lights)},
            "trace": {"ran": rays_gather > 0, "seconds": round(t["trace_s"], 4),
                      "rays": rays_gather,
                      # gi.bake.openings: the survey of where the sky comes in
                      "sky_survey_rays": int(result.rays.get("sky_survey", 0)),
                      "mrays_per_s": round(rays_gather / max(t["trace_s"], 1e-9) / 1e6, 3),
                      # gi.bake.sparse: where the gather ran, and the coarsest lattice
                      "gathered_texels": int(result.gathered_texels),
                      # gi.bake.regather: of those, blended texels gathered after all
                      "regathered_texels": regathered,
                      "lattice_spacing": int(result.interpolation.level.max())
                      if result.interpolation is not None else 1,
                      # gi.bake.lit: samples of the lit surfaces a texel drew, and why
                      "lit_samples": result.job.lit_samples if result.lit is not None else 0,
                      "lit_concentration": None if result.lit is None
                      else round(result.lit.concentration, 2),
                      # gi.bake.openings: the sky's, where lit samples aim through them too
                      "sky_concentration": None if result.lit is None
                      or result.lit.sky_concentration is None
                      else round(result.lit.sky_concentration, 2)},
            "bounces": {"ran": result.bounces_run > 0, "seconds": round(t["bounces_s"], 4),
                        "count": result.bounces_run, "converged": result.converged},
            # gi.bake.calibrate's pilot, the points' shrinkage toward their neighbours and
            # the error estimate's parts
            "calibrate": {"ran": "calibrate_s" in t,
                          "seconds": round(t.get("calibrate_s", 0.0), 4)},
            "refine": {"ran": "refine_s" in t, "seconds": round(t.get("refine_s", 0.0), 4),
                       "rays": int(result.rays.get("refine", 0))},
            **{k: {"ran": True, "seconds": round(v, 4)} for k, v in extra_timings.items()},
        },
        "plan": result.plan.to_json() if result.plan is not None else None,
        "bake_key": result.key,
        "reused": list(result.reused),
        "rays": int(sum(result.rays.values())),
        "camera": {"eye": [float(v) for v in result.scene.view()[0]],
                   "target": [float(v) for v in result.scene.view()[1]],
                   "exposure": lightmaps.exposure},
        "error": {**error_summary(result.irradiance, result.std_error),
                  "calibration": result.calibration.to_json(),
                  "variance_share": variance_share(result)},
        "adaptive": result.adaptive,
        "methods": {"shadows": s.shadows, "visibility": s.visibility,
                    "shadow_map": {"resolution": s.shadow_map_resolution, "bias": s.shadow_bias,
                                   "pcf": s.shadow_pcf} if s.shadows == "map" else None,
                    "peel": {"resolution": s.peel_resolution, "layers": s.peel_layers,
                             "overflow": result.peel_overflow}
                    if s.visibility == "peel" else None,
                    "leak_guard": {"rejected_texels": int(result.rejected.sum())}
                    if result.rejected is not None else None,
                    **lightmaps.info},
        "warnings": list(dict.fromkeys(result.scene.warnings + layout.warnings)),  # each once
        # only where asked for: a flat bake's report stays as it was
        **({"directional": directional_report(lightmaps.sh, s.directional)}
           if lightmaps.sh is not None else {}),
    }


def directional_report(sh: np.ndarray, mode: str) -> dict:
    """report.json's directional block: the file, its channels in the file's order, and
    whether they fit half floats (else they are written as float)."""
    pixels, names = sh_pixels(sh, mode)
    return {"mode": mode, "file": SH_IMAGE, "channels": list(names),
            "pixel_type": "half" if fits_half(pixels) else "float"}


def glb_primitives(result: BakeResult, pos: np.ndarray, nrm: np.ndarray) -> list[Primitive]:
    """The static meshes as the atlas cut them, a primitive for each page a mesh lies on, with
    their lightmap UVs normalised to that page, and the dynamic meshes as they are; pos and
    nrm are the layout's triangle corners and normals (gi.atlas.raster.triangle_arrays)."""
    scene, layout = result.scene, result.atlas.layout
    page = layout.face_pages()
    uv = (layout.uv - (page * layout.page_height)[:, None, None] * [0.0, 1.0]) / [
        layout.width, layout.page_height]
    out = []
    for mesh_id in np.unique(layout.mesh_ids):
        for k in np.unique(page[layout.mesh_ids == mesh_id]):
            sel = (layout.mesh_ids == mesh_id) & (page == k)
            mesh = scene.meshes[mesh_id]
            corners = mesh.faces[layout.face_ids[sel]].ravel()
            out.append(Primitive(mesh.name, mesh.node, mesh.material, pos[sel].reshape(-1, 3),
                                 nrm[sel].reshape(-1, 3),
                                 None if mesh.uv0 is None else mesh.uv0[corners],
                                 uv[sel].reshape(-1, 2), page=int(k)))
    for mesh in scene.dynamic_meshes:
        corners = mesh.faces.ravel()
        out.append(Primitive(mesh.name, mesh.node, mesh.material, mesh.positions[corners],
                             mesh.normals[corners],
                             None if mesh.uv0 is None else mesh.uv0[corners], None, True))
    return out


def dynamic_meshes(scene: Scene) -> list[DynamicMesh]:
    """The dynamic meshes as unindexed triangles, for the viewer to light with SH probes."""
    out = []
    for m in scene.dynamic_meshes:
        mat = scene.materials[m.material]
        out.append(DynamicMesh(m.name, m.positions[m.faces].reshape(-1, 3).astype(np.float32),
                               m.normals[m.faces].reshape(-1, 3).astype(np.float32),
                               np.asarray(mat.diffuse, np.float32),
                               np.asarray(mat.emission, np.float32)))
    return out


def final_images(result: BakeResult) -> Lightmaps:
    """The bake's final images; a bake made with post=False has none to write."""
    if result.lightmaps is None:
        raise ValueError("this BakeResult has no final images: bake it with post=True "
                         "(gi.bake.pipeline.with_lightmaps)")
    return result.lightmaps


def write_bake_outputs(rt: Runtime, result: BakeResult, out: str | Path | BakeFolder,
                       timings: dict | None = None, warn=None,
                       preview: bool | PreviewRender = True,
                       probes: Callable[[], ProbeSet | None] | None = None) -> list[Path]:
    """Every output of a bake. A path is written whole (gi.output.folder.writing_bake); a
    BakeFolder is written into as it is (the caller's writing_bake gave it). `preview`:
    preview.png rendered by gi-view (a PreviewRender started earlier into this folder, or
    True: started now), else (False) the tone-mapped radiance atlas. The files gi-view reads
    come first: the preview draws while the rest and the glTF files are written. `probes`
    (gi.probes.bake.bake_probes of this result, or None): captured on a thread of their own
    while the images are written (the device traces while the host encodes), and written as
    probes.json before the viewer is told to draw; its time is the report's `probes` pass."""
    if not isinstance(out, BakeFolder):
        with writing_bake(out) as folder:
            written = write_bake_outputs(rt, result, folder, timings, warn, preview, probes)
        return [Path(out) / p.name for p in written]
    folder = out
    render = PreviewRender(folder.path, folder.preview_file()) if preview is True else preview
    try:
        return _write_outputs(rt, result, folder, dict(timings or {}), warn, render, probes)
    finally:
        if render:
            render.cancel()  # the outputs failed before it rendered: it leaves, or is waited for


def _timed_probes(probes: Callable[[], ProbeSet | None], extra: dict) -> ProbeSet | None:
    t = time.perf_counter()
    found = probes()
    if found is not None:
        extra["probes"] = time.perf_counter() - t
    return found


def _write_outputs(rt: Runtime, result: BakeResult, folder: BakeFolder, extra: dict, warn,
                   render: PreviewRender | bool,
                   probes: Callable[[], ProbeSet | None] | None) -> list[Path]:
    t0 = time.perf_counter()
    images = final_images(result)
    pages = result.atlas.layout.pages
    radiance8 = tonemap(images.radiance, images.exposure)
    prims = glb_primitives(result, result.tri_pos, result.tri_normal)
    # the probes' thread is the only other one to use the device from here on, so the A_lm
    # table is made before it starts
    alm = pack_rgba(alm_table_analytic(rt, ALM_SIZE, PROBE_LMAX), ALM_SIZE)
    # the glTF files' PNGs (zlib: 0.2 s at 512^2) are encoded on a second thread while the
    # EXRs are written (both release the GIL); the same bytes on whichever thread
    with ThreadPoolExecutor(1, thread_name_prefix="gi-probes") as capture, \
            ThreadPoolExecutor(1, thread_name_prefix="gi-png") as pool:
        probe_set = capture.submit(_timed_probes, probes, extra) if probes else None
        textures = pool.submit(lambda: [lightmap_texture(p, images.exposure)
                                        for p in np.split(images.lightmap, pages)])
        unlit = pool.submit(unlit_glb, prims, np.split(radiance8, pages))
        # without gi-view, preview.png is the radiance atlas: encoded there too
        atlas_preview = pool.submit(folder.write_preview, radiance8) if not render else None
        written = _write_folder(rt, result, folder, extra, images, render, alm, probe_set)
        directional = None if images.sh is None else (result.settings.directional, [
            [coefficient_texture(name, values)
             for name, values in coefficient_groups(p, result.settings.directional)]
            for p in np.split(images.sh, pages)])
        glb, glb_warnings = baked_glb(result.scene, prims, textures.result(),
                                      PROBES if folder.has_probes() else None, directional)
        written.append(folder.write_baked_glb(glb))
        written.append(folder.write_unlit_glb(unlit.result()))
        if atlas_preview is not None:
            atlas_preview.result()
    for text in glb_warnings:
        result.scene.warnings.append(text)
        if warn:
            warn(text)
    t1 = time.perf_counter()
    extra["outputs"] = result.timings.get("post_s", 0.0) + t1 - t0
    if render:
        try:
            render.render()
        except Exception as err:  # no EGL: show the radiance atlas instead of a rendered view
            if warn:
                warn(f"no OpenGL for the preview ({err}): preview.png shows the lightmap atlas")
            folder.write_preview(radiance8)
    extra["preview"] = time.perf_counter() - t1  # what it added after the outputs
    return written + [folder.preview_file(), folder.write_report(
        report(result, rt, extra))]


def _write_folder(rt: Runtime, result: BakeResult, folder: BakeFolder, extra: dict,
                  images: Lightmaps, render: PreviewRender | bool, alm: np.ndarray,
                  probe_set: Future | None) -> list[Path]:
    """The images, the texels, the dynamic meshes and the probes: first what gi-view reads,
    then, for a preview, the report and word to gi-view that all it reads is there, then the
    rest."""
    layout = result.atlas.layout
    mask = result.atlas.mask
    chart = np.where(mask, layout.chart[np.maximum(result.atlas.triangle, 0)], -1)
    files = {"lightmap": images.lightmap, "direct": images.no_bounce,
             "radiance": images.radiance, "error": images.error, "albedo": images.albedo,
             "emission": images.emission, "chart": chart.astype(np.float32),
             "alm_rgba": alm}
    about = {"gi:version": __version__, "gi:scene": result.scene.name,
             "gi:settings": json.dumps(dataclasses.asdict(result.settings), default=str)}
    written = [folder.write_image(name, files[name], about) for name in VIEWED]
    samples = result.samples
    written.append(folder.write_texels(Texels(
        samples.texel, samples.position, layout.width, layout.height,
        result.atlas.triangle.ravel()[samples.texel], layout.uv.astype(np.float32),
        result.tri_pos.astype(np.float32), result.rejected if result.rejected is not None
        else np.zeros(len(samples.texel), bool), layout.pages)))
    written.append(folder.write_dynamic_meshes(dynamic_meshes(result.scene)))
    found = probe_set.result() if probe_set is not None else None
    if found is not None:
        written += folder.write_probes(found)
    if render:
        folder.write_report(report(result, rt, extra))
        render.tell()
    written += [folder.write_image(name, img, about) for name, img in files.items()
                if name not in VIEWED]
    if images.sh is not None:
        written.append(folder.write_sh(images.sh, result.settings.directional, about))
    return written
