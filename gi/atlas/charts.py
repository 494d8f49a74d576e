"""Planar charts for meshes too big for xatlas's chart search: faces clustered by normal.

Each face's normal falls in one cell of a cube map of directions (6 x N x N cells, N =
NORMAL_CELLS); a chart is a connected set of faces (sharing an edge) whose normals fall in the
same cell, so every chart is a near-planar patch: its normals lie within one cell (at most
~arctan(1/N)·√2 from the cell's centre). A chart is projected onto the plane of its mean normal
and turned to the tightest of a few bounding boxes (principal axes, its largest triangle's
edges), in world units. Near-linear time in faces (trimesh's face adjacency, one
connected-components pass): a million triangles in seconds.
A box's faces are one chart each; a sphere is 6 N² patches.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

NORMAL_CELLS = 3  # cube-map cells per face side: charts span at most ~25 degrees of normal


def normal_cells(normals: np.ndarray, cells: int = NORMAL_CELLS) -> np.ndarray:
    """(F,) the cube-map cell of each unit normal: major axis and sign, then an N x N grid."""
    a = np.abs(normals)
    axis = np.argmax(a, axis=1)
    rows = np.arange(len(normals))
    major = normals[rows, axis]
    u = normals[rows, (axis + 1) % 3] / np.maximum(np.abs(major), 1e-30)
    v = normals[rows, (axis + 2) % 3] / np.maximum(np.abs(major), 1e-30)
    iu = np.clip(((u + 1) / 2 * cells).astype(np.int64), 0, cells - 1)
    iv = np.clip(((v + 1) / 2 * cells).astype(np.int64), 0, cells - 1)
    face = 2 * axis + (major < 0)
    return (face * cells + iu) * cells + iv


def planar_charts(positions: np.ndarray, faces: np.ndarray,
                  cells: int = NORMAL_CELLS) -> tuple[np.ndarray, np.ndarray]:
    """(F,) chart index of each face, and (F, 3, 2) its corners projected on its chart's
    plane, turned to its tightest box (_tight_rotation), in world units (each chart's minimum
    at 0, 0)."""
    tri = positions[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(n, axis=1)
    unit = n / np.maximum(area2, 1e-30)[:, None]
    cell = normal_cells(unit, cells)
    i, j = trimesh.graph.face_adjacency(faces=faces).T
    keep = cell[i] == cell[j]
    f = len(faces)
    graph = coo_matrix((np.ones(int(keep.sum())), (i[keep], j[keep])), shape=(f, f))
    count, chart = connected_components(graph, directed=False)
    # each chart's plane: its area-weighted mean normal, and a frame in it
    mean = np.zeros((count, 3))
    for k in range(3):
        mean[:, k] = np.bincount(chart, n[:, k], minlength=count)
    mean /= np.maximum(np.linalg.norm(mean, axis=1, keepdims=True), 1e-30)
    helper = np.where((np.abs(mean[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    t = np.cross(mean, helper)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(mean, t)
    uv = np.stack([np.einsum("fvk,fk->fv", tri, t[chart]),
                   np.einsum("fvk,fk->fv", tri, b[chart])], axis=2)  # (F, 3, 2)
    uv = _tight_rotation(uv, chart, count)
    lo = np.full((count, 2), np.inf)
    np.minimum.at(lo, chart, uv.min(axis=1))
    return chart, uv - lo[chart][:, None, :]


def _tight_rotation(uv: np.ndarray, chart: np.ndarray, count: int) -> np.ndarray:
    """Each chart's 2D corners turned to the tightest bounding box among a few angles: its
    principal axes, and the three edges of its largest triangle (the smallest box of a convex
    polygon has a side along one of its edges, so a rectangle's own edges are among these;
    principal axes alone may turn a square by 45 degrees, doubling its box)."""
    c = uv.mean(axis=1)
    w = np.bincount(chart, minlength=count).astype(float)
    m = np.stack([np.bincount(chart, c[:, k], minlength=count) for k in range(2)], 1)
    m /= np.maximum(w, 1)[:, None]
    d = c - m[chart]
    sxx = np.bincount(chart, d[:, 0] ** 2, minlength=count)
    syy = np.bincount(chart, d[:, 1] ** 2, minlength=count)
    sxy = np.bincount(chart, d[:, 0] * d[:, 1], minlength=count)
    area = 0.5 * np.abs(np.cross(uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]))
    big = np.full(count, -1)
    order = np.lexsort((area, chart))  # per chart, its largest triangle last
    big[chart[order]] = order
    edges = uv[big][:, [1, 2, 0]] - uv[big]  # (count, 3, 2)
    angles = np.concatenate([0.5 * np.arctan2(2 * sxy, sxx - syy)[:, None],
                             np.arctan2(edges[..., 1], edges[..., 0])], axis=1)  # (count, 4)
    best, best_area = np.zeros(count), np.full(count, np.inf)
    for k in range(angles.shape[1]):
        turned = _turn(uv, angles[chart, k])
        lo = np.full((count, 2), np.inf)
        hi = np.full((count, 2), -np.inf)
        np.minimum.at(lo, chart, turned.min(axis=1))
        np.maximum.at(hi, chart, turned.max(axis=1))
        box = np.prod(hi - lo, axis=1)
        better = box < best_area * (1 - 1e-9)
        best[better], best_area[better] = angles[better, k], box[better]
    return _turn(uv, best[chart])


def _turn(uv: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(F, 3, 2) corners turned by -angle (F,): the direction `angle` becomes the x axis."""
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x, y = uv[..., 0], uv[..., 1]
    return np.stack([cos * x + sin * y, -sin * x + cos * y], axis=2)
