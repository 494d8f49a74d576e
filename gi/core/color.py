"""Colour conventions: linear Rec. 709 RGB throughout (docs/conventions.md)."""

from __future__ import annotations

import numpy as np

# the luminance of linear Rec. 709 RGB (ITU-R BT.709): how E's colour is reduced to one number
# for error estimates, convergence tests and power
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """Linear values of sRGB-encoded ones in [0, 1] (IEC 61966-2-1's inverse), in their own
    float type: how 8-bit colour textures and vertex colours come in."""
    x = np.asarray(encoded)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).astype(x.dtype)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1) of linear values, clipped to [0, 1]: how gi's
    linear RGB is shown in 8-bit images (previews, the baked glTF's textures)."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
