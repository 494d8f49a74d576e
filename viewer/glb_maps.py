"""What gi-view reads from a baked.glb beyond its meshes: the textures its materials name.

- The lightmap: `MSFT_lightmap`'s RGBM PNG, E = rgb * a * range (gi.scene.rgbm).
- A directional bake's L1 SH: the signed-RGBM PNGs that `extras.gi.directional` names,
  c = (2 rgb - 1) * a * range, decoded here to floats before the GPU filters them
  (docs/consume.md), as (H, W, 4, 3) L00, L1m1, L10, L11 per colour (MonoSH expanded).
- Normal maps: each material's `normalTexture` as unit tangent-space normals (glTF 3.9.3:
  n = 2 rgb - 1, x and y times its `scale`).
"""

from __future__ import annotations

import io

import numpy as np

from gi.scene.rgbm import signed_rgbm_decode
from gi.sh.lightmap import from_mono


def texture_pixels(tree: dict, blob: bytes, texture: int) -> np.ndarray:
    """(H, W, 4) float32 in [0, 1] of an embedded texture's image (a baked.glb's are PNGs)."""
    from PIL import Image

    view = tree["bufferViews"][tree["images"][tree["textures"][texture]["source"]]["bufferView"]]
    start = view.get("byteOffset", 0)
    image = Image.open(io.BytesIO(blob[start:start + view["byteLength"]])).convert("RGBA")
    return np.asarray(image, np.float32) / 255.0


def rgbm_lightmap(tree: dict, blob: bytes, spec: dict) -> np.ndarray:
    """(H, W, 3) E of an MSFT_lightmap extension's RGBM texture."""
    rgbm = texture_pixels(tree, blob, spec["lightmapTexture"]["index"])
    return rgbm[..., :3] * rgbm[..., 3:] * float(spec["extras"]["range"])


def directional_sh(tree: dict, blob: bytes, block: dict) -> np.ndarray:
    """(H, W, 4, 3) L1 SH from an extras.gi.directional block."""
    def group(name: str) -> np.ndarray:
        ref = block["coefficients"][name]
        q = np.round(texture_pixels(tree, blob, ref["index"]) * 255)
        return signed_rgbm_decode(q, float(ref["range"]))

    if block["mode"] == "monosh":
        return from_mono(np.concatenate([group("L00"), group("L1")], axis=-1))
    return np.stack([group(n) for n in ("L00", "L1m1", "L10", "L11")], axis=-2).astype(
        np.float32)


def normal_maps(tree: dict, blob: bytes) -> dict[int, np.ndarray]:
    """{material index: (H, W, 3) unit tangent-space normals} of the materials with one."""
    out = {}
    for i, m in enumerate(tree.get("materials", [])):
        info = m.get("normalTexture") if isinstance(m, dict) else None
        if not isinstance(info, dict) or "index" not in info:
            continue
        n = texture_pixels(tree, blob, info["index"])[..., :3] * 2 - 1
        n[..., :2] *= float(info.get("scale", 1.0))
        out[i] = (n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-6)).astype(
            np.float32)
    return out
