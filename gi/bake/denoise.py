"""Denoising lightmaps with Open Image Denoise's lightmap filter (`RTLightmap`, via pyoidn,
which ships OIDN's CPU device and trained weights).

The filter sees an image, not an atlas: run on the whole atlas it would blur one chart into
its neighbours, which are other surfaces far away in the scene. So it runs chart by chart:
each chart's bounding box (with a margin of MARGIN texels for the filter's footprint) is
cut out, every texel of the box that is not the chart's own is filled from the chart (the
gutter dilation, grown to the box), the box is filtered, and only the chart's texels are
written back. Gutters are dilated again afterwards.
"""

from __future__ import annotations

import numpy as np

from gi.atlas.dilate import dilate
from gi.core.errors import GiError

MARGIN = 8  # texels of context around each chart


def _filter(image: np.ndarray) -> np.ndarray:
    try:
        import pyoidn
    except ImportError:  # a dependency of gi-toolkit, so only a broken install lands here
        raise GiError("denoising (BakeSettings.denoise) needs pyoidn: pip install pyoidn") from None
    return pyoidn.denoise(np.ascontiguousarray(image, np.float32),
                          filter_type=pyoidn.OIDN_FILTER_TYPE_RT_LIGHTMAP)


def denoise_lightmap(image: np.ndarray, mask: np.ndarray, chart: np.ndarray,
                     padding: int) -> np.ndarray:
    """`image` (H, W, 3) HDR lightmap denoised chart by chart; `mask` (H, W) filled texels,
    `chart` (H, W) their chart ids; gutters dilated `padding` texels afterwards."""
    h, w = mask.shape
    out = np.where(mask[..., None], image, 0).astype(np.float32)
    ids = np.where(mask, chart, -1)
    for c in np.unique(ids[mask]):
        own = ids == c
        ys, xs = np.nonzero(own)
        y0, y1 = max(ys.min() - MARGIN, 0), min(ys.max() + MARGIN + 1, h)
        x0, x1 = max(xs.min() - MARGIN, 0), min(xs.max() + MARGIN + 1, w)
        box_own = own[y0:y1, x0:x1]
        crop = np.where(box_own[..., None], image[y0:y1, x0:x1], 0).astype(np.float32)
        crop, _ = dilate(crop, box_own, max(crop.shape[:2]))
        crop = np.maximum(crop, 0)  # OIDN takes non-negative HDR
        filtered = _filter(crop)
        out[y0:y1, x0:x1][box_own] = filtered[box_own]
    return dilate(out, mask, padding)[0]
