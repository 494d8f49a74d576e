"""The lightmap as glTF carries it: RGBM in an 8-bit PNG, E = rgb * a * range (docs/consume.md
says how an engine decodes it, and to decode before filtering); and a directional lightmap's
SH coefficients, which have a sign, as signed RGBM: c = (2 rgb - 1) * a * range, with the
`extras.gi.directional` block that names them (docs/consume.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gi.core.fileio import png_bytes
from gi.scene.glb import GlbWriter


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


def coefficient_texture(name: str, values: np.ndarray) -> CoefficientTexture:
    """One coefficient group (H, W, 3) as signed RGBM, its range the group's largest |value|."""
    r = float(max(np.abs(np.nan_to_num(values)).max(initial=0.0), 1e-6))
    return CoefficientTexture(name, png_bytes(signed_rgbm_encode(values, r)), r)


# how an engine turns extras.gi.directional's textures into E for a normal n (world space)
DIRECTIONAL_EVALUATE = {
    "sh": "E(n) = max(0, 0.886227 L00 + 1.023327 (L1m1 n.y + L10 n.z + L11 n.x)), per colour",
    "monosh": "E(n) = max(0, 0.886227 L00 + 1.023327 (L1.r n.y + L1.g n.z + L1.b n.x) L00 / "
              "lum(L00)), per colour, lum = 0.2126 r + 0.7152 g + 0.0722 b"}


def directional_blocks(g: GlbWriter, sampler: int, mode: str,
                        pages: list[list[CoefficientTexture]]) -> list[dict]:
    """extras.gi.directional for each page: its coefficient textures and how to decode them."""
    blocks = []
    for page, textures in enumerate(pages):
        suffix = f" page {page}" if len(pages) > 1 else ""
        coefficients = {}
        for t in textures:
            image = g.image(t.png, "image/png", f"gi {t.name}{suffix} (signed RGBM)")
            coefficients[t.name] = {"index": g.texture(image, sampler, f"gi {t.name}{suffix}"),
                                    "range": t.range}
        blocks.append({"mode": mode, "texCoord": 1, "encoding": "signed RGBM",
                       "decode": "(2 rgb - 1) * a * range", "coefficients": coefficients,
                       "evaluate": DIRECTIONAL_EVALUATE[mode],
                       "convention": "real SH, world axes, L1m1 along y, L10 z, L11 x: "
                                     "gi docs/conventions.md"})
    return blocks
