"""Gutter dilation of atlas images: fill `steps` texels around the charts.

One step gives every empty texel that has filled 8-neighbours their mean, so that bilinear taps
at a chart's edge never read an empty texel; `steps` steps grow the filled region that far.
Which texels a step fills (its ring) depends on the mask alone, so `Rings` finds them once and
a dilation is a gather over each ring in turn, a few percent of the atlas, instead of a pass
over every texel per step: the bounces dilate B over the same mask every bounce.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# ring texels gathered at once: (this, 8, C) float32, 32 MB a channel
SPREAD_CHUNK = 1 << 20
# the 8 neighbours, in the order their values are summed (rows, then columns)
_OFFSETS = tuple((dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx)


@dataclass(frozen=True)
class Rings:
    """The texels each step of a dilation of `mask` fills, and what it fills them from."""

    mask: np.ndarray  # (H, W) bool: the filled texels it starts from
    texels: tuple[np.ndarray, ...]  # ring r: flat indices of the texels step r + 1 fills
    neighbours: tuple[np.ndarray, ...]  # (n_r, 8) their filled neighbours (_OFFSETS), -1: none
    count: tuple[np.ndarray, ...]  # (n_r, 1) float32: how many there are
    reached: np.ndarray  # (H, W) bool: filled after the steps

    def spread(self, values: np.ndarray) -> np.ndarray:
        """(H*W, C) float32 `values` with each ring's texels set to the mean of their filled
        neighbours, ring after ring; every other texel keeps its value exactly. The sums run
        in _OFFSETS' order in float32 (an absent neighbour adds +0, which changes no sum)."""
        out = np.array(values, np.float32, copy=True)
        for flat, nb, n in zip(self.texels, self.neighbours, self.count):
            # a ring's texels read only texels filled before it, so it goes in pieces
            for at in range(0, len(flat), SPREAD_CHUNK):
                part = slice(at, at + SPREAD_CHUNK)
                near = np.take(out, np.maximum(nb[part], 0), axis=0)  # (n, 8, C): one gather
                near[nb[part] < 0] = 0.0
                total = np.zeros((len(near), out.shape[1]), np.float32)
                for k in range(nb.shape[1]):
                    total += near[:, k]
                out[flat[part]] = total / n[part]
        return out

    def dilate(self, image: np.ndarray) -> np.ndarray:
        """(H, W, C) `image` dilated: its mask's texels kept exactly, the rings' filled,
        every other texel 0."""
        flat = np.where(self.mask.reshape(-1, 1), np.asarray(image).reshape(self.mask.size, -1),
                        np.float32(0))
        return self.spread(flat).reshape(np.shape(image))


def rings(mask: np.ndarray, steps: int) -> Rings:
    """The rings of `steps` dilation steps of (H, W) `mask` (stopping early where nothing
    is left to reach)."""
    h, w = mask.shape
    start = np.asarray(mask, bool)
    filled = start.copy()
    ys, xs = np.mgrid[0:h, 0:w]
    texels, neighbours, count = [], [], []
    for _ in range(max(steps, 0)):
        padded = np.pad(filled, 1)
        seen = np.zeros((len(_OFFSETS), h, w), bool)
        for k, (dy, dx) in enumerate(_OFFSETS):
            seen[k] = padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
        ring = ~filled & seen.any(axis=0)
        if not ring.any():
            break
        flat = np.flatnonzero(ring)
        y, x = ys.ravel()[flat], xs.ravel()[flat]
        nb = np.stack([np.where(seen[k].ravel()[flat], (y + dy) * w + (x + dx), -1)
                       for k, (dy, dx) in enumerate(_OFFSETS)], axis=1)
        texels.append(flat)
        neighbours.append(nb)
        count.append((nb >= 0).sum(axis=1, keepdims=True).astype(np.float32))
        filled |= ring
    return Rings(start, tuple(texels), tuple(neighbours), tuple(count), filled)


def gutter_rings(mask: np.ndarray, padding: int) -> Rings:
    """The dilation of an atlas's images and of what a gather reads: `padding` + 1 texels
    around the charts, one more than the gutter, so that a bilinear tap of a gutter texel
    reads a filled one too."""
    return rings(mask, padding + 1)


def dilate(image: np.ndarray, mask: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(image, mask) with empty texels within `steps` of a filled one filled by neighbours.

    `image` is (H, W, C); filled texels keep their values exactly, texels not reached are 0.
    """
    if steps <= 0 or mask.all() or not mask.any():
        return image.astype(np.float32), mask.astype(bool)
    r = rings(mask, steps)
    return r.dilate(image), r.reached
