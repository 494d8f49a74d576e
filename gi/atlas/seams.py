"""UV seams: one 3D edge in two places of the lightmap, and their stitching.

Edges are matched by their 3D end points, welded at 1e-7 of the scene size, so meshes whose
vertices are split for flat shading or by the unwrapper still find their seams, and so do two
separate objects that touch along an edge (a floor modelled in two pieces). An edge used by
exactly two triangles whose UV end points differ is a seam; its two UV edges are returned
with their end points in corresponding order.

A seam is `smooth` where the two sides' shading normals agree at both end points: there E
is one continuous function of position, so the lightmap must agree along the edge, and
`stitch` makes it (least squares over the texels under the seam's bilinear taps, after
Castano's seam stitching for The Witness). At a crease (a box's corner, flat shaded) E jumps
for real and the seam is left alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gi.atlas.uv import AtlasLayout


@dataclass
class Seams:
    uv_a: np.ndarray  # (S, 2, 2) texel coordinates of the edge's end points in one chart
    uv_b: np.ndarray  # (S, 2, 2) the same end points in the other chart
    tri_a: np.ndarray  # (S,) layout triangle of side a
    tri_b: np.ndarray  # (S,) layout triangle of side b
    smooth: np.ndarray  # (S,) bool: the shading normals agree across the edge

    def __len__(self) -> int:
        return len(self.tri_a)


SMOOTH_COS = 0.999  # shading normals within 2.6 degrees: one surface
STITCH_WEIGHT = 16.0  # seam agreement against keeping each texel's value (least squares)


def find_seams(pos: np.ndarray, nrm: np.ndarray, layout: AtlasLayout, size: float,
               weld: float | None = None) -> Seams:
    """The seams of `layout`, whose triangles have corners `pos` and shading normals `nrm`
    (F, 3, 3, gi.atlas.raster.triangle_arrays) in a scene `size` across."""
    step = (weld if weld is not None else 1e-7 * max(size, 1e-30))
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
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    swapped = a > b  # so that end point 0 is always the lower vertex id
    key = np.stack([lo, hi], axis=1)
    order = np.lexsort((hi, lo))
    key, owner, ca, cb, swapped = key[order], owner[order], ca[order], cb[order], swapped[order]
    same_next = np.all(key[1:] == key[:-1], axis=1)
    # manifold edges: exactly two uses (not three or more)
    first = np.nonzero(same_next & ~np.r_[same_next[1:], False] & ~np.r_[False, same_next[:-1]])[0]
    i, j = first, first + 1
    uv = layout.uv

    def ends(k, table):
        p0 = table[owner[k], np.where(swapped[k], cb[k], ca[k])]
        p1 = table[owner[k], np.where(swapped[k], ca[k], cb[k])]
        return np.stack([p0, p1], axis=1)

    ua, ub = ends(i, uv), ends(j, uv)
    na, nb = ends(i, nrm), ends(j, nrm)
    na = na / np.maximum(np.linalg.norm(na, axis=2, keepdims=True), 1e-30)
    nb = nb / np.maximum(np.linalg.norm(nb, axis=2, keepdims=True), 1e-30)
    smooth = np.all(np.einsum("ijk,ijk->ij", na, nb) >= SMOOTH_COS, axis=1)
    differ = np.abs(ua - ub).max(axis=(1, 2)) > 1e-3
    return Seams(ua[differ], ub[differ], owner[i][differ], owner[j][differ], smooth[differ])


def _points(seams: Seams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points along each seam, two per texel of its longer side: (uv_a, uv_b, seam index)."""
    length = np.maximum(np.linalg.norm(seams.uv_a[:, 1] - seams.uv_a[:, 0], axis=1),
                        np.linalg.norm(seams.uv_b[:, 1] - seams.uv_b[:, 0], axis=1))
    count = np.maximum(2, np.ceil(2 * length)).astype(int)
    index = np.repeat(np.arange(len(seams)), count)
    t = np.concatenate([(np.arange(c) + 0.5) / c for c in count])[:, None] if len(count) \
        else np.zeros((0, 1))
    pa = seams.uv_a[index, 0] * (1 - t) + seams.uv_a[index, 1] * t
    pb = seams.uv_b[index, 0] * (1 - t) + seams.uv_b[index, 1] * t
    return pa, pb, index


def _bilinear(points: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(P, 4) flat texel indices and weights of bilinear taps at points in texel units
    (texel centres at +0.5, clamped at the image's border, as a GPU samples)."""
    h, w = shape
    x, y = points[:, 0] - 0.5, points[:, 1] - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    idx, wts = [], []
    for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        xi = np.clip(x0 + dx, 0, w - 1).astype(np.int64)
        yi = np.clip(y0 + dy, 0, h - 1).astype(np.int64)
        idx.append(yi * w + xi)
        wts.append((fx if dx else 1 - fx) * (fy if dy else 1 - fy))
    return np.stack(idx, axis=1), np.stack(wts, axis=1)


def seam_jump(image: np.ndarray, seams: Seams) -> np.ndarray:
    """(S,) the mean |difference| between the two sides' bilinear lookups along each seam
    (image (H, W) or (H, W, C): the norm over channels)."""
    if not len(seams):
        return np.zeros(0)
    img = image.reshape(image.shape[0] * image.shape[1], -1).astype(np.float64)
    pa, pb, index = _points(seams)
    ia, wa = _bilinear(pa, image.shape[:2])
    ib, wb = _bilinear(pb, image.shape[:2])
    diff = np.einsum("pk,pkc->pc", wa, img[ia]) - np.einsum("pk,pkc->pc", wb, img[ib])
    per_point = np.linalg.norm(diff, axis=1)
    return np.bincount(index, per_point, len(seams)) / np.bincount(index, None, len(seams))


DIRECT_SOLVE_TEXELS = 50_000  # stitch's system solved directly up to here, by CG past it


def conjugate_gradient(a, b: np.ndarray) -> np.ndarray:
    """a^-1 b for stitch's a = I + w M^T M: symmetric positive definite, its eigenvalues in
    [1, 1 + w |M|^2]; by Jacobi-preconditioned CG to 1e-10 of |b|, far below the float32 the
    image is kept in."""
    from scipy.sparse import diags
    from scipy.sparse.linalg import cg

    x, info = cg(a, b, x0=b, rtol=1e-10, atol=0.0, maxiter=10_000,
                 M=diags(1.0 / a.diagonal()))
    if info != 0:
        raise RuntimeError(f"seam stitching did not converge ({info})")
    return x


def stitch(image: np.ndarray, seams: Seams, weight: float = STITCH_WEIGHT) -> np.ndarray:
    """`image` (H, W, C) with the smooth seams' two sides made to agree: the least-squares
    x minimising |x - x0|^2 + weight sum_points |bilinear_a(x) - bilinear_b(x)|^2 over the
    texels the seams' taps read (every other texel keeps its value)."""
    return stitch_images([image], seams, weight)[0]


def stitch_images(images: list[np.ndarray], seams: Seams,
                  weight: float = STITCH_WEIGHT) -> list[np.ndarray]:
    """`stitch` of images (H, W, C_i) of one atlas, by one system built once for them all
    (each image's solution the same bits as on its own)."""
    from scipy.sparse import csr_matrix, identity
    from scipy.sparse.linalg import spsolve

    sel = Seams(seams.uv_a[seams.smooth], seams.uv_b[seams.smooth], seams.tri_a[seams.smooth],
                seams.tri_b[seams.smooth], seams.smooth[seams.smooth])
    if not len(sel) or not images:
        return list(images)
    h, w = images[0].shape[:2]
    pa, pb, _ = _points(sel)
    ia, wa = _bilinear(pa, (h, w))
    ib, wb = _bilinear(pb, (h, w))
    cols = np.concatenate([ia, ib], axis=1)
    vals = np.concatenate([wa, -wb], axis=1)
    touched, local = np.unique(cols, return_inverse=True)
    rows = np.repeat(np.arange(len(pa)), 8)
    m = csr_matrix((vals.ravel(), (rows, local.ravel())), shape=(len(pa), len(touched)))
    a = (identity(len(touched)) + weight * (m.T @ m)).tocsc()
    flats = [image.reshape(h * w, -1).astype(np.float64) for image in images]
    x0s = [flat[touched] for flat in flats]
    if len(touched) <= DIRECT_SOLVE_TEXELS:
        xs = [spsolve(a, x0).reshape(x0.shape) for x0 in x0s]
    else:  # SuperLU's fill-in grows past this (128k texels of 86k seams: 320 s, CG 20 s)
        xs = [np.stack([conjugate_gradient(a, b) for b in x0.T], axis=1) for x0 in x0s]
    out = []
    for image, flat, x in zip(images, flats, xs):
        flat[touched] = x
        out.append(flat.reshape(image.shape).astype(image.dtype))
    return out
