"""8-bit images as a scene's textures, read one way for every format (glTF, OBJ's MTL, the TOML
scene file): colour linear from sRGB, alpha where the image carries one."""

from __future__ import annotations

import numpy as np

from gi.core.color import srgb_decode


def srgb_to_linear(image) -> np.ndarray:
    """(H, W, 3) linear float32 from an 8-bit sRGB PIL image (colour textures are sRGB)."""
    return srgb_decode(np.asarray(image.convert("RGB"), np.float32) / 255.0)


def image_alpha(image) -> np.ndarray | None:
    """(H, W) the alpha channel of a PIL image (a palette's transparency included); None
    where it has none."""
    if image.mode in ("RGBA", "LA", "PA") or "transparency" in image.info:
        return np.asarray(image.convert("RGBA"), np.float32)[..., 3] / 255.0
    return None
