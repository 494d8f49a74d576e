"""Tangent space for normal-mapped materials: glTF's TANGENT (xyz, w) at each corner.

glTF 2.0 (spec 3.7.2.1) asks for MikkTSpace tangents where a primitive has none, and the
bitangent is B = w cross(N, T). This builds them the way MikkTSpace does (Mikkelsen 2008,
ch. 3-4): each triangle's dP/du from its texture coordinates, projected into the plane of each
corner's normal, weighted by the corner's angle, summed over the corners that share a vertex
(the same position, normal and UV) and a handedness, and normalised. It leaves out
MikkTSpace's splitting of a vertex's triangles into edge-connected groups, which changes only
vertices whose triangles meet at that vertex alone.

glTF's v runs down the image and a normal map's +Y points up it (spec 3.9.3), so w is the sign
of cross(N, T) against -dP/dv: +1 for an unmirrored mapping, -1 for a mirrored one (three.js's
`computeMikkTSpaceTangents(negateSign=true)` and Blender's exporter flip MikkTSpace's w for
the same reason).
"""

from __future__ import annotations

import numpy as np

# what makes a glTF material need a tangent space (the validator's NormalTextureInfo and
# anisotropy): its normal map, a clearcoat normal map, an anisotropy direction
TANGENT_TEXTURES = ("normalTexture", "clearcoatNormalTexture", "anisotropyTexture")


def needs_tangents(material: dict) -> bool:
    """Whether a glTF material's textures are read in tangent space."""
    def walk(obj) -> bool:
        if isinstance(obj, dict):
            return any(k in TANGENT_TEXTURES or walk(v) for k, v in obj.items())
        return isinstance(obj, list) and any(map(walk, obj))
    return walk(material)


def corner_tangents(positions: np.ndarray, normals: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(3F, 4) unit tangents and handedness w = +-1 for unindexed triangle corners
    (positions, unit normals, glTF texture coordinates, each (3F, ·)). A vertex whose
    triangles give no direction (no UV area) gets a tangent perpendicular to its normal."""
    p = positions.reshape(-1, 3, 3).astype(np.float64)
    t_uv = uv.reshape(-1, 3, 2).astype(np.float64)
    n = normals.astype(np.float64)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = t_uv[:, 1] - t_uv[:, 0], t_uv[:, 2] - t_uv[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > 1e-20 * np.maximum(np.abs(d1).max(axis=1) * np.abs(d2).max(axis=1), 1e-300)
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    dp_du = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv  # the chain rule through the UV map
    dp_dv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * inv

    # per corner: dP/du in the corner normal's plane, unit, weighted by the corner's angle
    t = np.repeat(dp_du, 3, axis=0)
    t -= n * np.sum(n * t, axis=1, keepdims=True)
    length = np.linalg.norm(t, axis=1)
    good = np.repeat(ok, 3) & (length > 1e-30)
    t = np.where(good[:, None], t / np.where(good, length, 1.0)[:, None], 0.0)
    w = np.where(np.sum(np.cross(n, t) * -np.repeat(dp_dv, 3, axis=0), axis=1) < 0, -1.0, 1.0)
    t *= _corner_angles(p)[:, None]

    # one tangent a vertex and handedness: MikkTSpace's welded vertex
    key = np.concatenate([positions, normals, uv], axis=1).astype(np.float32)
    key = np.concatenate([key.view(np.uint32), (w < 0)[:, None].astype(np.uint32)], axis=1)
    _, group = np.unique(key, axis=0, return_inverse=True)
    group = group.ravel()
    total = np.zeros((group.max() + 1, 3))
    np.add.at(total, group, t)
    t = total[group]
    t -= n * np.sum(n * t, axis=1, keepdims=True)
    length = np.linalg.norm(t, axis=1)
    fallback = _perpendicular(n)
    t = np.where((length > 1e-12)[:, None], t / np.maximum(length, 1e-300)[:, None], fallback)
    return np.concatenate([t, w[:, None]], axis=1)


def _corner_angles(p: np.ndarray) -> np.ndarray:
    """(3F,) the interior angle of each triangle at each of its corners."""
    out = np.empty(p.shape[:2])
    for k in range(3):
        a = p[:, (k + 1) % 3] - p[:, k]
        b = p[:, (k + 2) % 3] - p[:, k]
        out[:, k] = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.sum(a * b, axis=1))
    return out.ravel()


def _perpendicular(n: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each unit normal (the axis it leans on least, crossed)."""
    axis = np.eye(3)[np.argmin(np.abs(n), axis=1)]
    t = np.cross(n, axis)
    return t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
