"""The lightmap as glTF carries it: RGBM in an 8-bit PNG, E = rgb * a * range (docs/consume.md
says how an engine decodes it, and to decode before filtering); and a directional lightmap's
SH coefficients, which have a sign, as signed RGBM: c = (2 rgb - 1) * a * range."""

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


def signed_rgbm_encode(values: np.ndarray, value_range: float) -> np.ndarray:
    """uint8 RGBA with (2 rgb - 1) * a * range = the value: a the texel's largest |value| over
    range (rounded up), rgb its three values over that, from [-1, 1] onto [0, 1]. Each value
    is kept within a * range / 255 <= (max |value| + range / 255) / 255 of itself."""
    x = np.nan_to_num(values) / value_range
    m = np.clip(np.ceil(np.abs(x).max(axis=-1) * 255) / 255, 1 / 255, 1.0)
    rgb = np.clip(0.5 + 0.5 * x / m[..., None], 0, 1)
    return np.concatenate([np.round(rgb * 255), np.round(m[..., None] * 255)],
                          axis=-1).astype(np.uint8)


def signed_rgbm_decode(rgba: np.ndarray, value_range: float) -> np.ndarray:
    """The values signed_rgbm_encode stored (float64)."""
    q = np.asarray(rgba, np.float64) / 255
    return (2 * q[..., :3] - 1) * q[..., 3:] * value_range


@dataclass
class CoefficientTexture:
    """One group of a directional lightmap's SH coefficients (RGB: a colour each, or for
    MonoSH's L1 the y, z, x coefficients of luminance) as a signed-RGBM PNG."""

    name: str  # gi.sh.lightmap.COEFFICIENTS', or "L1" (MonoSH's luminance L1)
    png: bytes
    range: float


def coefficient_textures(sh: np.ndarray, mode: str) -> list[CoefficientTexture]:
    """A page's L1 SH (H, W, 4, 3) as the textures baked.glb carries: L00, L1m1, L10, L11 (RGB
    each) for sh; L00 (RGB) and L1 (luminance's L1m1, L10, L11) for monosh."""
    from gi.sh.lightmap import COEFFICIENTS, to_mono

    if mode == "monosh":
        mono = to_mono(sh)
        groups = [("L00", mono[..., :3]), ("L1", mono[..., 3:])]
    else:
        groups = [(name, sh[..., k, :]) for k, name in enumerate(COEFFICIENTS)]
    out = []
    for name, values in groups:
        r = float(max(np.abs(np.nan_to_num(values)).max(initial=0.0), 1e-6))
        out.append(CoefficientTexture(name, png_bytes(signed_rgbm_encode(values, r)), r))
    return out
