"""Texel footprints: where each texel's square of the atlas lies on its triangle, so that the
direct light's shadow rays can leave from all over the texel (kernels/direct.cl) and a shadow
edge comes out box-filtered over the texel, as Bakery's and Unity's texel supersampling give,
instead of a step a texel wide.

The map from the atlas (in texels) to a triangle is affine. A point q of the atlas has the
barycentrics (l1, l2) = M^-1 (q - uv0), with M = [uv1 - uv0, uv2 - uv0], and lies at
P = P0 + l1 (P1 - P0) + l2 (P2 - P0). The kernel takes points of the texel's square (its centre
at (x + 1/2, y + 1/2), as gi.atlas.raster rasterises) and keeps those whose barycentrics are
all >= FOOTPRINT_INSET: the part of the texel on its own triangle.
"""

from __future__ import annotations

import numpy as np

FRAME_FLOATS = 16  # a triangle's row: uv0 (2), M^-1 (4, row-major), P0, P1 - P0, P2 - P0, flat
MIN_UV_AREA = 1e-12  # texels^2: a triangle with less has no map (its texels sample one point)


def triangle_frames(tri_uv: np.ndarray, tri_pos: np.ndarray) -> np.ndarray:
    """(F, 16) float32 rows of the atlas-to-surface map of triangles with lightmap UVs
    `tri_uv` (F, 3, 2, in texels) and corners `tri_pos` (F, 3, 3). Column 15 is 1 where the
    UVs have no area: the kernel then samples the texel's own point only."""
    uv = np.asarray(tri_uv, np.float64)
    pos = np.asarray(tri_pos, np.float64)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    flat = np.abs(det) < MIN_UV_AREA
    d = np.where(flat, 1.0, det)
    inv = np.stack([e2[:, 1], -e2[:, 0], -e1[:, 1], e1[:, 0]], axis=1) / d[:, None]
    rows = np.zeros((len(uv), FRAME_FLOATS))
    rows[:, 0:2] = uv[:, 0]
    rows[:, 2:6] = np.where(flat[:, None], 0.0, inv)
    rows[:, 6:9] = pos[:, 0]
    rows[:, 9:12] = pos[:, 1] - pos[:, 0]
    rows[:, 12:15] = pos[:, 2] - pos[:, 0]
    rows[:, 15] = flat
    return rows.astype(np.float32)


def texel_centres(texel: np.ndarray, width: int) -> np.ndarray:
    """(T, 2) float32: the centres, in atlas texels, of the flat atlas indices `texel`."""
    texel = np.asarray(texel, np.int64)
    return np.stack([texel % width + 0.5, texel // width + 0.5], axis=1).astype(np.float32)


def job_footprints(atlas, texel: np.ndarray, tri_pos: np.ndarray, wanted: bool) -> dict:
    """BakeJob's texel footprints where shadow rays of punctual lights spread over the texels
    (`wanted`): a row per triangle, each texel's triangle and centre in the atlas; none
    elsewhere."""
    if not wanted:
        return {}
    return {"frames": triangle_frames(atlas.layout.uv, tri_pos),
            "texel_tri": atlas.triangle.ravel()[texel].astype(np.int32),
            "texel_centre": texel_centres(texel, atlas.layout.width)}
