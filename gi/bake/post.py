"""The bake's last stage: its per-texel results as the final atlas images.

Post-processes of the lightmap, in this order: every image's gutters dilated (gi.atlas.dilate,
so that bilinear lookups near a chart's edge find the chart's values), then as the settings ask
denoised chart by chart (gi.bake.denoise, OIDN) and stitched across smooth UV seams
(gi.atlas.seams); E clamped at 0 (the stitch's least-squares fit and the denoiser can undershoot
at an edge); the radiance Le + rho E / pi made from the final E; for a directional bake the
L1 SH image (gi.sh.lightmap) from the irradiance vector, stitched like E but not denoised (the
denoiser takes light, not signed vectors), and from the final E, so that the SH gives that E
back at each texel's own normal. Also the exposure the previews
and the baked glTF's 8-bit lightmap show the radiance at. gi.output only encodes and writes
these images.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gi.atlas.dilate import Rings, gutter_rings
from gi.atlas.raster import Atlas
from gi.atlas.seams import find_seams, seam_jump, stitch_images
from gi.bake.denoise import denoise_lightmap
from gi.bake.samples import Samples
from gi.bake.settings import BakeSettings
from gi.core.color import LUMINANCE
from gi.envmap.preview import exposure_for
from gi.sh.lightmap import sh_from_vector


@dataclass
class Lightmaps:
    """The final atlas images (H, W, 3), gutters filled, and what made them."""

    lightmap: np.ndarray  # E
    no_bounce: np.ndarray  # E after no indirect bounce (BakeResult.no_bounce)
    radiance: np.ndarray  # Le + rho E / pi
    albedo: np.ndarray
    emission: np.ndarray
    error: np.ndarray  # (H, W) each texel's relative standard error (`relative_error`)
    exposure: float  # of the per-texel radiance, for 8-bit encodings (gi.envmap.preview)
    info: dict = field(default_factory=dict)  # what denoising and stitching did, for the report
    # (H, W, 4, 3) L1 SH per colour of the incident light (gi.sh.lightmap); None: a flat bake
    sh: np.ndarray | None = None


def relative_error(irradiance: np.ndarray, std_error: np.ndarray) -> np.ndarray:
    """(T,) each texel's standard error of E's luminance over that luminance (0 where E = 0)."""
    lum = irradiance @ LUMINANCE
    return np.where(lum > 0, std_error / np.maximum(lum, 1e-30), 0.0)


# A texel under this share of the bake's mean luminance shows black at any exposure that shows
# the rest (under one step of an 8-bit image exposed for the mean): the error summary's
# relative errors leave it out, since its E near 0 would blow them up (3e19 on a real scene)
DARK_SHARE = 1e-3


def error_summary(irradiance: np.ndarray, std_error: np.ndarray) -> dict[str, float | int]:
    """report.json's error statement: the relative standard error over the texels that show
    (mean, median, 95th percentile), its luminance-weighted mean over every texel (sum of the
    standard errors over the sum of E: what a blotch costs where the light is), and how many
    texels were too dark to count (DARK_SHARE)."""
    lum = irradiance @ LUMINANCE
    rel = relative_error(irradiance, std_error)
    shown = lum >= DARK_SHARE * lum.mean() if len(lum) and lum.mean() > 0 else \
        np.zeros(len(lum), bool)
    r = rel[shown]
    total = float(lum.sum())
    return {"relative_standard_error_mean": float(r.mean()) if len(r) else 0.0,
            "relative_standard_error_median": float(np.median(r)) if len(r) else 0.0,
            "relative_standard_error_p95": float(np.percentile(r, 95)) if len(r) else 0.0,
            "relative_standard_error_weighted": float(std_error.sum()) / total
            if total > 0 else 0.0,
            "dark_texels": int((~shown).sum())}


def atlas_image(atlas: Atlas, samples: Samples, values: np.ndarray,
                gutter: Rings | None = None) -> np.ndarray:
    """(H, W, C) atlas image of per-texel values (T, C) or (T,), its gutters dilated by
    `gutter` (gi.atlas.dilate.gutter_rings; None: left empty)."""
    h, w = atlas.layout.height, atlas.layout.width
    out = np.zeros((h * w,) + values.shape[1:], np.float32)
    out[samples.texel] = values
    out = out.reshape((h, w) + values.shape[1:])
    if gutter is not None:
        img = gutter.dilate(out if out.ndim == 3 else out[..., None])
        out = img if out.ndim == 3 else img[..., 0]
    return out


def post_stage(atlas: Atlas, samples: Samples, settings: BakeSettings,
               irradiance: np.ndarray, no_bounce: np.ndarray, std_error: np.ndarray,
               radiance: np.ndarray, tri_pos: np.ndarray, tri_normal: np.ndarray,
               scene_size: float, vector: np.ndarray | None = None) -> Lightmaps:
    """The final images of a bake's per-texel E, its no-bounce part, its standard error and
    radiance (and, given its irradiance vector (T, 3, 3), its L1 SH); `tri_pos`, `tri_normal`
    (F, 3, 3): the layout's triangles, where seams are found."""
    pad = settings.padding
    mask = atlas.mask
    gutter = gutter_rings(mask, pad)  # one dilation for every image
    albedo, emission = gutter.dilate(atlas.albedo), gutter.dilate(atlas.emission)
    images = {"lightmap": atlas_image(atlas, samples, irradiance, gutter),
              "no_bounce": atlas_image(atlas, samples, no_bounce, gutter)}
    vec = None if vector is None else \
        atlas_image(atlas, samples, vector.reshape(len(vector), 9), gutter)
    info: dict = {}
    if settings.denoise:
        chart = atlas.layout.chart[np.maximum(atlas.triangle, 0)]
        for name in images:
            images[name] = denoise_lightmap(images[name], mask, chart, pad + 1)
        info["denoise"] = {"ran": True}
    if settings.stitch:
        seams = find_seams(tri_pos, tri_normal, atlas.layout, scene_size)
        before = seam_jump(images["lightmap"], seams)
        names = list(images)
        stitched = stitch_images([images[n] for n in names] + ([vec] if vec is not None
                                                               else []), seams)
        images = dict(zip(names, stitched))
        vec = stitched[-1] if vec is not None else None
        after = seam_jump(images["lightmap"], seams)
        scale = float(np.abs(irradiance).mean()) or 1.0
        smooth = seams.smooth
        info["seams"] = {"edges": len(seams), "smooth": int(smooth.sum()),
                         "jump_before": float(before[smooth].mean()) / scale if smooth.any()
                         else 0.0,
                         "jump_after": float(after[smooth].mean()) / scale if smooth.any()
                         else 0.0}
    lightmap, bounce0 = (np.maximum(images[k], 0.0) for k in ("lightmap", "no_bounce"))
    sh = None
    if vec is not None:
        normal = atlas_image(atlas, samples, samples.normal, gutter)
        normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-30)
        sh = sh_from_vector(lightmap, normal, vec.reshape(vec.shape[:2] + (3, 3)),
                            mono=settings.directional == "monosh")
    return Lightmaps(lightmap, bounce0, emission + albedo * lightmap / np.pi, albedo, emission,
                     atlas_image(atlas, samples, relative_error(irradiance, std_error), gutter),
                     exposure_for(radiance), info, sh)
