"""The sparse gather's lattice (gi.bake.sparse): the cell of spacing s around a texel, its
corners' bilinear weights, and which corners may stand in for a texel. One test, Ward's,
serves the blend's corners, the points' smoothing and the finer lattices' surpluses alike."""

from __future__ import annotations

import numpy as np

WARD_A = 0.25  # the first-order relative change of E a gather point may stand in for
COS_NORMAL = 0.95  # normals within ~18 degrees
# a cell of spacing 2 may blend without a corner that is missing or on another chart (one
# texel of flat extrapolation at most) where the corners that stand in hold this much weight
MIN_COVER = 0.25


def cell_corners(x: np.ndarray, y: np.ndarray, s: int) -> tuple[np.ndarray, np.ndarray,
                                                             np.ndarray]:
    """(n, 4) corner x, y of each texel's lattice cell at spacing s, and bilinear weights."""
    x0, y0 = (x // s) * s, (y // s) * s
    fx, fy = (x - x0) / s, (y - y0) / s
    cx = np.stack([x0, x0 + s, x0, x0 + s], axis=1)
    cy = np.stack([y0, y0, y0 + s, y0 + s], axis=1)
    w = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], axis=1)
    return cx, cy, w


def stands_in(g: np.ndarray, t: np.ndarray, chart: np.ndarray, position: np.ndarray,
              normal: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Whether sample g may stand in for sample t (index arrays that broadcast): the same
    chart, normals within COS_NORMAL, and within Ward's radius of both. (np.take and the sums
    written out: the same bits as fancy indexing, einsum and np.linalg.norm, 7x faster.)"""
    ng, nt = np.take(normal, g, axis=0), np.take(normal, t, axis=0)
    cos = ng[..., 0] * nt[..., 0] + ng[..., 1] * nt[..., 1] + ng[..., 2] * nt[..., 2]
    e = np.take(position, g, axis=0) - np.take(position, t, axis=0)
    distance = np.sqrt(e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1] + e[..., 2] * e[..., 2])
    return (chart[g] == chart[t]) & (cos >= COS_NORMAL) & \
        (distance <= WARD_A * np.minimum(radius[g], radius[t]))


def standing_corners(x: np.ndarray, y: np.ndarray, s: int, index: np.ndarray,
                      shape: tuple[int, int], sub: np.ndarray, chart: np.ndarray,
                      position: np.ndarray, normal: np.ndarray, radius: np.ndarray):
    """For texels `sub` at atlas (x, y): their cell's corners at spacing s as texel-sample
    indices (n, 4; -1 where `index`, the atlas's map to samples, has none), the bilinear
    weights, which corners may stand in (same chart, normals within COS_NORMAL, within Ward's
    radius), and whether the cell may blend at all: every corner that weighs in stands in
    (none is missing, on another chart or failing the test; gi.bake.sparse says why), or, at
    spacing 2, none of the texel's own chart fails and those standing hold MIN_COVER."""
    h, w = shape
    cx, cy, bw = cell_corners(x, y, s)
    inside = (cx < w) & (cy < h)
    c = np.where(inside, index[np.minimum(cy, h - 1) * w + np.minimum(cx, w - 1)], -1)
    cc = np.maximum(c, 0)
    weighs = (c >= 0) & (bw > 0)
    ok = weighs & stands_in(cc, sub[:, None], chart, position, normal, radius)
    if s > 2:
        return c, bw, ok, ~((bw > 0) & ~ok).any(axis=1)
    own = weighs & (chart[cc] == chart[sub][:, None])
    blends = ~(own & ~ok).any(axis=1) & (np.where(ok, bw, 0.0).sum(axis=1) >= MIN_COVER)
    return c, bw, ok, blends


def point_levels(x: np.ndarray, y: np.ndarray, spacing: int) -> np.ndarray:
    """The coarsest lattice (a power of two up to `spacing`; 1: none) atlas texels (x, y)
    lie on."""
    r = np.ones(len(x), np.int64)
    s = 2
    while s <= spacing:
        r = np.where((x % s == 0) & (y % s == 0), s, r)
        s *= 2
    return r
