"""Tone mapping and panoramas for preview PNGs (display only: no lighting is computed here)."""

from __future__ import annotations

import numpy as np

from gi.core.color import LUMINANCE, srgb_encode
from gi.envmap.layout import Layout, direction_to_texel, equirect_directions

KEY = 0.8  # the mean luminance a preview's exposure brings the picture to


def exposure_for(radiance: np.ndarray) -> float:
    """The exposure of every preview (the bake's, gi-view's, the web page's, gi-bake sh's):
    KEY over the mean luminance of the radiance shown."""
    r = np.asarray(radiance, float).reshape(-1, 3)
    level = float(np.mean(np.maximum(r, 0) @ LUMINANCE)) if len(r) else 0.0
    return KEY / level if level > 0 else 1.0


def tonemap(linear: np.ndarray, exposure: float) -> np.ndarray:
    """uint8 sRGB of Reinhard x/(1+x) applied to exposure * linear RGB."""
    x = np.maximum(np.nan_to_num(linear * exposure), 0.0)
    return np.round(255 * srgb_encode(x / (1.0 + x))).astype(np.uint8)


def panorama(layout: Layout, texels: np.ndarray, height: int = 128) -> np.ndarray:
    """(height, 2 height, 3) equirect view of a map in any layout (nearest texel)."""
    d = equirect_directions(height)
    return texels[direction_to_texel(layout, d)]


def panorama_directions(height: int = 128) -> np.ndarray:
    return equirect_directions(height).reshape(-1, 3)
