"""baked.glb's RGBM lightmap read back in the tests, with its quantisation bound."""

import io

import numpy as np
from PIL import Image


def rgbm_lightmap(tree: dict, blob: bytes, ext: dict) -> tuple[np.ndarray, np.ndarray]:
    """(E decoded, bound) of the texture an `MSFT_lightmap` extension names: per channel
    |decoded - E| <= 0.5/255 * a * range (rgb rounded; a as the file holds it)."""
    tex = tree["textures"][ext["lightmapTexture"]["index"]]
    view = tree["bufferViews"][tree["images"][tex["source"]]["bufferView"]]
    start = view.get("byteOffset", 0)
    rgbm = np.asarray(Image.open(io.BytesIO(blob[start:start + view["byteLength"]])),
                      np.float64) / 255
    value_range = ext["extras"]["range"]
    decoded = rgbm[..., :3] * rgbm[..., 3:] * value_range
    return decoded, 0.5 / 255 * rgbm[..., 3:] * value_range * (1 + 1e-6)
