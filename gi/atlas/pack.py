"""Packing rectangles into one atlas: charts (gi.atlas.charts) and whole per-mesh atlases.

Shelf packing, tallest first (the next-fit decreasing-height rule): rectangles sorted by height
are laid left to right along a shelf as wide as the atlas; a shelf is as tall as its first
rectangle. Sizes include `padding` texels on each side of every rectangle's content, so charts
lie at least 2 x padding apart. For charts of similar height this fills 80-90% of the shelves.
"""

from __future__ import annotations

import numpy as np


def shelf_pack(sizes: np.ndarray, width: int) -> tuple[np.ndarray, int]:
    """(n, 2) integer lower-left offsets for rectangles `sizes` (n, 2) (width, height, whole
    texels) on shelves `width` wide, and the height used. A rectangle wider than `width`
    gets a shelf of its own (the caller checks the width)."""
    order = np.argsort(-sizes[:, 1], kind="stable")
    out = np.zeros((len(sizes), 2), np.int64)
    x = y = shelf = 0
    for k in order:
        w, h = int(sizes[k, 0]), int(sizes[k, 1])
        if x + w > width and x > 0:  # this shelf is full: start the next above it
            y += shelf
            x, shelf = 0, 0
        out[k] = (x, y)
        x += w
        shelf = max(shelf, h)
    return out, y + shelf


def pack_square(extent: np.ndarray, padding: int, resolution: int | None,
                density: float | None) -> tuple[np.ndarray, float, int, int]:
    """Offsets (n, 2) in texels for charts of world-unit `extent` (n, 2), the density
    (texels per unit) they are drawn at, and the atlas's width and height. With `resolution`
    R the density is the largest found that fits R x R (by bisection); with `density` the atlas
    is as tall as the shelves need at a width of about the square root of their area."""
    def sizes(d: float) -> np.ndarray:
        return np.ceil(extent * d).astype(np.int64) + 1 + 2 * padding

    if density is not None:
        s = sizes(density)
        width = int(max(np.ceil(np.sqrt((s[:, 0] * s[:, 1]).sum() * 1.1)), s[:, 0].max()))
        offsets, height = shelf_pack(s, width)
        return offsets + padding, density, width, height
    area = float((extent[:, 0] * extent[:, 1]).sum())
    hi = resolution / np.sqrt(max(area, 1e-30))  # no packing does better than this
    lo = 0.0
    best = None
    for _ in range(24):
        mid = (lo + hi) / 2
        s = sizes(mid)
        offsets, height = shelf_pack(s, resolution)
        if s[:, 0].max() <= resolution and height <= resolution:
            lo, best = mid, (offsets, mid)
        else:
            hi = mid
    if best is None:
        return None, 0.0, resolution, resolution
    return best[0] + padding, best[1], resolution, resolution
