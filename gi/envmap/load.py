"""Environment maps in: files (any layout) and procedural skies, as flat texel arrays.

A map is (layout, texels): `texels` is (T, 3) float32 linear RGB radiance in the layout's flat
texel order (gi.envmap.layout). Bad texels (NaN, Inf, negative) are repaired to 0 and counted,
so no NaN ever reaches a kernel; the caller warns with the count.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.core.fileio import read_image
from gi.core.limits import MAX_RADIANCE
from gi.envmap.layout import Layout, detect_layout, directions, image_to_texels


@dataclass(frozen=True)
class EnvMap:
    layout: Layout
    texels: np.ndarray  # (T, 3) float32
    repaired: int = 0  # texels that were NaN, Inf or negative and are now 0


def repair(texels: np.ndarray) -> tuple[np.ndarray, int]:
    """Texels with NaN, Inf or negative channels set to 0; returns (texels, how many)."""
    bad = ~np.isfinite(texels) | (texels < 0)
    count = int(np.count_nonzero(bad.any(axis=-1)))
    if count:
        texels = np.where(bad, 0.0, texels).astype(np.float32)
    return texels, count


def load_envmap(path: str | Path, layout: str = "auto") -> EnvMap:
    """Read an .exr/.hdr environment map; the layout comes from the image's shape."""
    image = read_image(path)
    lay, arrangement = detect_layout(image.shape, layout)
    texels, count = repair(image_to_texels(image, arrangement))
    peak = float(texels.max(initial=0.0))
    if peak > MAX_RADIANCE:
        raise GiError(f"{path}: its brightest texel is {peak:.3g}, beyond the {MAX_RADIANCE:g} "
                      "gi accepts (float32 sums would overflow)")
    return EnvMap(lay, np.ascontiguousarray(texels, np.float32), count)


def sky(layout: Layout, zenith=(0.3, 0.5, 1.0), horizon=(1.0, 1.0, 1.0), ground=(0.0, 0.0, 0.0),
        sun_direction=(0.3, 0.8, 0.5), sun_radiance=0.0, sun_cos_radius=0.99996) -> EnvMap:
    """A procedural sky: zenith-to-horizon gradient above, `ground` below, an optional sun disc.

    The default sun disc (cos radius 0.99996, about 0.5 degrees across like the real sun) at
    radiance 1e5..1e6 times the sky is the brief's hard HDR case.
    """
    d = directions(layout)
    up = np.clip(d[:, 1], 0.0, 1.0)[:, None]
    rgb = np.where(d[:, 1:2] > 0, np.asarray(horizon) * (1 - up) + np.asarray(zenith) * up,
                   np.asarray(ground, float))
    if sun_radiance > 0:
        s = np.asarray(sun_direction, float)
        s /= np.linalg.norm(s)
        rgb = rgb + sun_radiance * (d @ s >= sun_cos_radius)[:, None]
    return EnvMap(layout, np.ascontiguousarray(rgb, np.float32))
