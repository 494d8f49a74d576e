"""The texel samples a bake works on: the atlas's filled texels, compacted (paper §6.1's
position and normal atlases, one row a texel), and the ray offset that keeps their rays off
their own surface."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from gi.atlas.raster import Atlas
from gi.core.runtime import Runtime, to_device
from gi.scene.model import Scene


@dataclass
class Samples:
    """The filled texels of the atlas, compacted: what the kernels work on."""

    texel: np.ndarray  # (T,) flat atlas index
    position: np.ndarray  # (T, 3) float32
    normal: np.ndarray  # (T, 3) unit shading normal
    geo_normal: np.ndarray  # (T, 3) the face normal, turned to the shading normal's side
    albedo: np.ndarray  # (T, 3)
    emission: np.ndarray  # (T, 3)
    position_buf: cl.Buffer | None = None
    normal_buf: cl.Buffer | None = None
    geo_normal_buf: cl.Buffer | None = None


def texel_samples(rt: Runtime, atlas: Atlas, pos: np.ndarray) -> Samples:
    """The atlas's filled texels; `pos` (F, 3, 3): the layout's triangle corners."""
    mask = atlas.mask.ravel()
    texel = np.nonzero(mask)[0]
    tri = atlas.triangle.ravel()[texel]
    face = np.cross(pos[tri, 1] - pos[tri, 0], pos[tri, 2] - pos[tri, 0])
    face /= np.maximum(np.linalg.norm(face, axis=1, keepdims=True), 1e-30)
    shade = atlas.normal.reshape(-1, 3)[texel].astype(np.float64)
    # a texel's rays leave on the side its shading normal faces
    face = np.where((np.einsum("ij,ij->i", face, shade) < 0)[:, None], -face, face)
    s = Samples(texel, atlas.position.reshape(-1, 3)[texel].copy(), shade.astype(np.float32),
                face.astype(np.float32), atlas.albedo.reshape(-1, 3)[texel].copy(),
                atlas.emission.reshape(-1, 3)[texel].copy())
    return upload_samples(rt, s)


def upload_samples(rt: Runtime, s: Samples) -> Samples:
    s.position_buf = to_device(rt, s.position)
    s.normal_buf = to_device(rt, s.normal)
    s.geo_normal_buf = to_device(rt, s.geo_normal)
    return s


def ray_offset(scene: Scene, samples: Samples) -> float:
    """Self-intersection offset: 1e-5 of the scene's size, and never under 64 float32 ulps of
    the largest coordinate, so 1 mm and 10 km scenes bake alike."""
    extent = float(np.abs(samples.position).max()) if len(samples.position) else 1.0
    return max(1e-5 * scene.size, 64 * np.finfo(np.float32).eps * extent)
