"""`gi-bake sample`: the baked irradiance at given points, for comparing a bake with
measurements or another renderer. Each point goes to the nearest texel sample; the point is
projected onto that texel's triangle and the lightmap is read bilinearly at its UV."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from gi.core.errors import GiError
from gi.output.folder import BakeFolder


def read_points(path: Path) -> np.ndarray:
    if not path.is_file():
        raise GiError(f"{path}: no such file")
    rows = []
    with open(path, newline="") as f:
        for n, row in enumerate(csv.reader(f), 1):
            if not row or not "".join(row).strip():
                continue
            try:
                rows.append([float(v) for v in row[:3]])
                if len(row) < 3:
                    raise ValueError
            except ValueError:
                if n == 1 and [c.strip().lower() for c in row[:3]] == ["x", "y", "z"]:
                    continue  # the header
                raise GiError(f"{path}:{n}: expected x,y,z numbers, got {','.join(row)!r}")
    pts = np.array(rows, float).reshape(-1, 3)
    if not np.all(np.isfinite(pts)):
        raise GiError(f"{path}: points must be finite")
    return pts


def bilinear(image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Bilinear lookup at texel-space coordinates (texel centres at i + 1/2), clamped."""
    h, w = image.shape[:2]
    x = np.clip(xy[:, 0] - 0.5, 0, w - 1)
    y = np.clip(xy[:, 1] - 0.5, 0, h - 1)
    x0, y0 = np.minimum(x.astype(int), w - 2).clip(0), np.minimum(y.astype(int), h - 2).clip(0)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    return ((image[y0, x0] * (1 - fx) + image[y0, x1] * fx) * (1 - fy)
            + (image[y1, x0] * (1 - fx) + image[y1, x1] * fx) * fy)


def closest_barycentric(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Barycentrics of the point of each triangle (n, 3, 3) nearest to p (n, 3)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    e1, e2 = b - a, c - a
    n = np.cross(e1, e2)
    n2 = np.maximum(np.einsum("ij,ij->i", n, n), 1e-300)
    q = p - (np.einsum("ij,ij->i", p - a, n) / n2)[:, None] * n  # onto the plane
    v = np.einsum("ij,ij->i", np.cross(q - a, e2), n) / n2
    w = np.einsum("ij,ij->i", np.cross(e1, q - a), n) / n2
    bary = np.stack([1 - v - w, v, w], axis=1).clip(0, None)
    return bary / np.maximum(bary.sum(axis=1, keepdims=True), 1e-300)


def sample_points(folder: BakeFolder, points_csv: Path) -> np.ndarray:
    """(n, 6) rows x, y, z, E_r, E_g, E_b."""
    pts = read_points(points_csv)
    texels = folder.texels()
    lightmap = folder.image("lightmap")
    _, nearest = cKDTree(texels.position).query(pts)
    tri = texels.triangle[nearest]
    tri_pos, tri_uv = texels.tri_pos.astype(float), texels.tri_uv.astype(float)
    w = closest_barycentric(pts, tri_pos[tri])
    uv = np.einsum("nk,nkc->nc", w, tri_uv[tri])
    return np.concatenate([pts, bilinear(lightmap, uv)], axis=1)
