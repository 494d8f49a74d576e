"""UV seams: the same mesh edge in two charts, which the bake stitches (paper §6.1).

Edges are matched by their 3D end points, welded at 1e-7 of the scene size, so meshes whose
vertices are split for flat shading or by the unwrapper still find their seams. An edge used
by exactly two triangles whose UV end points differ is a seam; its two UV edges are returned
with their end points in corresponding order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .atlas_uv import AtlasLayout
from .scene import Scene


@dataclass
class Seams:
    uv_a: np.ndarray  # (S, 2, 2) texel coordinates of the edge's end points in one chart
    uv_b: np.ndarray  # (S, 2, 2) the same end points in the other chart
    tri_a: np.ndarray  # (S,) layout triangle of side a
    tri_b: np.ndarray  # (S,) layout triangle of side b

    def __len__(self) -> int:
        return len(self.tri_a)


def find_seams(scene: Scene, layout: AtlasLayout, weld: float | None = None) -> Seams:
    from .atlas import triangle_arrays

    pos, _, _ = triangle_arrays(scene, layout)
    step = (weld if weld is not None else 1e-7 * max(scene.size, 1e-30))
    q = np.round(pos.reshape(-1, 3) / step).astype(np.int64)
    _, vid = np.unique(q, axis=0, return_inverse=True)
    vid = vid.reshape(-1, 3)
    tri = np.arange(len(vid))
    corners = np.array([[0, 1], [1, 2], [2, 0]])
    a = vid[:, corners[:, 0]].ravel()
    b = vid[:, corners[:, 1]].ravel()
    owner = np.repeat(tri, 3)
    ca = np.tile(corners[:, 0], len(vid))
    cb = np.tile(corners[:, 1], len(vid))
    mesh = layout.mesh_ids[owner]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    swapped = a > b  # so that end point 0 is always the lower vertex id
    key = np.stack([mesh, lo, hi], axis=1)
    order = np.lexsort((hi, lo, mesh))
    key, owner, ca, cb, swapped = key[order], owner[order], ca[order], cb[order], swapped[order]
    same_next = np.all(key[1:] == key[:-1], axis=1)
    # manifold edges: exactly two uses (not three or more)
    first = np.nonzero(same_next & ~np.r_[same_next[1:], False] & ~np.r_[False, same_next[:-1]])[0]
    i, j = first, first + 1
    uv = layout.uv

    def ends(k):
        p0 = uv[owner[k], np.where(swapped[k], cb[k], ca[k])]
        p1 = uv[owner[k], np.where(swapped[k], ca[k], cb[k])]
        return np.stack([p0, p1], axis=1)

    ua, ub = ends(i), ends(j)
    differ = np.abs(ua - ub).max(axis=(1, 2)) > 1e-3
    return Seams(ua[differ], ub[differ], owner[i][differ], owner[j][differ])
