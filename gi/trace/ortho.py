"""Orthographic frames along a direction (kernels/ortho.cl), for the shadow map (gi.trace.shadow_map,
paper §6.2) and depth separation (gi.bake.peel, §6.3).

A frame covers the scene's bounding sphere (centre c, radius R) with res x res square pixels
of size s = 2R / res; depths run from 0 (a radius before c) to 2R along the direction.
"""

from __future__ import annotations

import numpy as np


def bounding_sphere(triangles: np.ndarray) -> tuple[np.ndarray, float]:
    """(centre, radius) of the box around (F, 3, 3) triangles; radius never 0."""
    pts = triangles.reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo) / 2) * (1 + 1e-4)
    return centre, max(radius, 1e-30)


def tangent_frame(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit t, b with (t, b, d) right-handed and orthonormal (Duff et al. 2017, as sampling.cl)."""
    s = 1.0 if d[2] >= 0 else -1.0
    a = -1.0 / (s + d[2])
    c = d[0] * d[1] * a
    t = np.array([1 + s * d[0] ** 2 * a, s * c, -s * d[0]])
    b = np.array([c, s + d[1] ** 2 * a, -d[1]])
    return t, b


def ortho_frame(direction: np.ndarray, centre: np.ndarray, radius: float, res: int) -> np.ndarray:
    """The 16 floats of kernels/ortho.cl's frame looking along `direction`."""
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    t, b = tangent_frame(d)
    o = centre - radius * (d + t + b)
    f = np.zeros(16, np.float32)
    f[0:3], f[3:6], f[6:9], f[9:12] = o, t, b, d
    f[12], f[13] = 2 * radius / res, res
    return f


RASTER_BANDS = 32  # work-items sharing one triangle's rows (ortho.cl's rasterisers)


def raster_sizes(triangles: int) -> tuple[tuple[int, int], tuple[int, int]]:
    """(global, local) sizes of a rasteriser launch: triangles x RASTER_BANDS row bands."""
    group = 8
    return (-(-max(triangles, 1) // group) * group, RASTER_BANDS), (group, 1)
