"""The lightmap as glTF carries it: RGBM in an 8-bit PNG, E = rgb * a * range (docs/consume.md
says how an engine decodes it, and to decode before filtering)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gi.core.fileio import png_bytes


@dataclass
class Lightmap:
    """The lightmap as the file carries it."""

    png: bytes  # RGBM: E = rgb * a * range
    range: float
    exposure: float  # what the preview and gi-view multiply radiance by before tone mapping


def rgbm_encode(linear: np.ndarray, value_range: float) -> np.ndarray:
    """uint8 RGBA with rgb * a * range = the value (a rounded up to keep rgb <= 1)."""
    x = np.maximum(np.nan_to_num(linear), 0) / value_range
    m = np.clip(np.ceil(x.max(axis=-1) * 255) / 255, 1 / 255, 1.0)
    rgb = np.clip(x / m[..., None], 0, 1)
    return np.concatenate([np.round(rgb * 255), np.round(m[..., None] * 255)],
                          axis=-1).astype(np.uint8)


def rgbm_range(lightmap: np.ndarray) -> float:
    """The range an RGBM lightmap is stored with: its brightest value, so that nothing clips.
    A value v >= range/255 keeps a relative error <= 0.5/255 in each channel; below that the
    absolute error is at most 0.5 range/255^2."""
    return float(max(np.max(np.nan_to_num(lightmap), initial=0.0), 1e-6))


def lightmap_texture(lightmap: np.ndarray, exposure: float) -> Lightmap:
    r = rgbm_range(lightmap)
    return Lightmap(png_bytes(rgbm_encode(lightmap, r)), r, exposure)
