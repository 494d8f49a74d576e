"""The sparse gather's blend made continuous across the border between two lattice spacings
(gi.bake.sparse): each texel adds the surpluses of the finer lattices' gather points inside
its cell (hierarchical-basis interpolation, Yserentant 1986)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gi.bake.lattice import cell_corners, point_levels, standing_corners, stands_in

if TYPE_CHECKING:  # scipy is imported where used (gi.cli.bake preloads it)
    from scipy.sparse import csr_matrix


def level_surplus(points: np.ndarray, level: np.ndarray, shape: tuple[int, int],
                  texel: np.ndarray, chart: np.ndarray, position: np.ndarray,
                  normal: np.ndarray, radius: np.ndarray, spacing: int) -> csr_matrix:
    """(T, G) the blend's hierarchical part, for the gather `points` and each texel's `level`
    (gi.bake.sparse.interpolation). A texel interpolated at spacing s adds, for each finer
    lattice L = s/2, s/4, .. 2, the surplus d(q) = G(q) - P(q) of each gather point q whose
    coarsest lattice is L and which is a corner of the texel's L-cell, times q's bilinear
    weight there, where q may stand in for it (`stands_in`). P(q) is the same interpolation
    at q from the coarser lattices, so d is what q knows that they do not. Inside a cell
    whose finer points are all there this is the bilinear blend of the finest of them, as
    the texels interpolated at that spacing take it: the blend is continuous across the
    border between two spacings, where the cell's corners alone left a step. A texel with no
    finer point in its cell adds nothing (so a lattice of one spacing blends as before); a
    point whose coarser cells may not stand in for it (a contact) has no P and adds nothing.

    Measured on builtin:room 512² (256 directions, 3 bounces, against 1024 directions at
    every texel): the error's mean step between neighbouring texels of two spacings was
    0.054 (1.75x the 0.031 between texels of one spacing), 0.040 with the surpluses; the
    mean error 4.40% -> 4.26%, FLIP 0.0464 -> 0.0446 (docs/bench-flip.md)."""
    from scipy.sparse import csr_matrix

    h, w = shape
    g = len(points)
    xg, yg = texel[points] % w, texel[points] // w
    lattice = point_levels(xg, yg, spacing)
    at = np.full(h * w, -1, np.int64)  # atlas texel -> point
    at[texel[points]] = np.arange(g)
    index = np.full(h * w, -1, np.int64)  # atlas texel -> sample
    index[texel] = np.arange(len(texel))
    point_of = np.full(len(texel), -1, np.int64)
    point_of[points] = np.arange(g)
    has = np.zeros(g, bool)  # points with a surplus
    surplus = csr_matrix((g, g))

    def hats(sub: np.ndarray, top: np.ndarray, finest: int) -> csr_matrix:
        """(n, G) sum over L in [finest, top / 2] of the L-cell corners' weights times
        their surpluses, for samples `sub` interpolated at spacings `top`."""
        out = csr_matrix((len(sub), g))
        x, y = texel[sub] % w, texel[sub] // w
        L = spacing // 2
        while L >= finest:
            live = np.nonzero(top > L)[0]
            if len(live):
                cx, cy, bw = cell_corners(x[live], y[live], L)
                inside = (cx < w) & (cy < h)
                q = np.where(inside, at[np.minimum(cy, h - 1) * w + np.minimum(cx, w - 1)], -1)
                qq = np.maximum(q, 0)
                r, k = np.nonzero((q >= 0) & (bw > 0) & has[qq] & (lattice[qq] == L))
                keep = stands_in(points[q[r, k]], sub[live[r]], chart, position, normal, radius)
                r, k = r[keep], k[keep]
                if len(r):
                    hat = csr_matrix((bw[r, k], (live[r], q[r, k])), shape=(len(sub), g))
                    out = out + hat @ surplus
            L //= 2
        return out

    L = spacing // 2
    while L >= 2:
        new = np.nonzero(lattice == L)[0]
        if len(new):
            base, top = _point_base(new, points, xg, yg, L, spacing, index, shape, chart,
                                    position, normal, radius, point_of)
            found = top > 0
            p = base + hats(points[new], top, 2 * L)
            rows = new[found]
            pf = p.tocsr()[np.nonzero(found)[0]].tocoo()  # P of the points that have one
            d = csr_matrix((np.concatenate([np.ones(len(rows)), -pf.data]),
                            (np.concatenate([rows, rows[pf.row]]),
                             np.concatenate([rows, pf.col]))), shape=(g, g))  # e_q - P(q)
            surplus = (surplus + d).tocsr()
            has[rows] = True
        L //= 2
    t = np.arange(len(texel))
    return hats(t, level.astype(np.int64), 2).tocsr()


def _point_base(new: np.ndarray, points: np.ndarray, xg: np.ndarray, yg: np.ndarray, L: int,
                spacing: int, index: np.ndarray, shape: tuple[int, int], chart: np.ndarray,
                position: np.ndarray, normal: np.ndarray, radius: np.ndarray,
                point_of: np.ndarray) -> tuple[csr_matrix, np.ndarray]:
    """For points `new` (whose coarsest lattice is L): (n, G) the bilinear weights of the
    coarsest cell, of spacing `spacing` .. 2L, that blends for each (the blend's own test,
    its corners gather points), and that spacing (0: none)."""
    from scipy.sparse import csr_matrix

    n, g = len(new), len(points)
    top = np.zeros(n, np.int64)
    rows, cols, vals = [], [], []
    todo = np.arange(n)
    s = spacing
    while s >= 2 * L and len(todo):
        sub = points[new[todo]]
        c, bw, ok, blends = standing_corners(xg[new[todo]], yg[new[todo]], s, index, shape,
                                              sub, chart, position, normal, radius)
        pc = point_of[np.maximum(c, 0)]
        keep = blends & ~(ok & (pc < 0)).any(axis=1)
        wk = np.where(ok, bw, 0.0)[keep]
        r, k = np.nonzero(wk > 0)
        rows.append(todo[keep][r])
        cols.append(pc[keep][r, k])
        vals.append((wk / wk.sum(axis=1, keepdims=True))[r, k])
        top[todo[keep]] = s
        todo = todo[~keep]
        s //= 2
    base = csr_matrix((np.concatenate(vals) if vals else np.zeros(0),
                       (np.concatenate(rows) if rows else np.zeros(0, np.int64),
                        np.concatenate(cols) if cols else np.zeros(0, np.int64))), shape=(n, g))
    return base, top
