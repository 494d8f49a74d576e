"""The filter that the sparse gather's shrinkage moves a gather point toward (gi.bake.sparse,
`Interpolation.shrink`): a local linear fit over the point's neighbours on its own lattice.

Each point p has neighbours q at lattice offsets d_q (in units of its lattice's spacing,
|d| <= SMOOTH_TAPS' reach) that may stand in for it (gi.bake.lattice.stands_in: the same
chart, normals, Ward's radius), each weighted by the binomial w_q. The filter is the
intercept of the weighted least-squares plane G ~ a + b . d through them (local linear
regression; Fan and Gijbels 1996 for why it, unlike the weighted mean, has no first-order
bias where the neighbourhood is one-sided):

    S G(p) = sum_q h_q G(q),   h_q = (w_q / W) (1 - dbar^T C^+ (d_q - dbar))

with W = sum w_q, dbar = sum w_q d_q / W and C = sum w_q (d_q - dbar)(d_q - dbar)^T / W,
its pseudo-inverse C^+ taken over the eigenvalues of at least MIN_SPREAD (a direction in
which the neighbours barely spread carries no slope). Where the neighbourhood is whole and
symmetric dbar = 0 and h is the binomial itself; at a chart border, a contact or where the
lattice changes spacing, the weighted mean would pull a point toward the side its neighbours
lie on by the slope times dbar, and this does not: a plane stays a plane wherever the
neighbours spread at least MIN_SPREAD, or not at all, in each direction.

h can be negative there, so the shrinkage pools its bias estimate with the binomial's
weights (`pool`), which are not.

Measured on builtin:cornell 512² at defaults (two seeds, FLIP against the converged
reference, whole commands in turn): 0.00320 -> 0.00305 against the binomial mean, the same
time; builtin:room 512² (3 bounces) unchanged at 0.0238. A 7 x 7 window read the same.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gi.bake.lattice import point_levels, stands_in

if TYPE_CHECKING:  # scipy is imported where used (gi.cli.bake preloads it beside the bake)
    from scipy.sparse import csr_matrix

# the binomial over a point's lattice neighbours, 5 x 5: measured on builtin:room 512² (256
# directions, 3 bounces, 3 seeds, against bench_flip's reference; the weighted mean then)
# FLIP 0.0405 (3 x 3) -> 0.0387, mean error 1.61% -> 1.56%, +0.1 s of the host's sparse
# algebra; 7 x 7 0.0382 for +0.2 s; the Cornell box 512² at 256 and 1024 directions the same
SMOOTH_TAPS = (1, 4, 6, 4, 1)
# in lattice spacings squared; a whole window's spread is 1 each way, two columns' 0.24
MIN_SPREAD = 0.2


def point_smoothing(points: np.ndarray, shape: tuple[int, int], texel: np.ndarray,
                    chart: np.ndarray, position: np.ndarray, normal: np.ndarray,
                    radius: np.ndarray, spacing: int) -> tuple[csr_matrix, csr_matrix]:
    """((G, G) the local linear filter h over each of the gather `points`' neighbours on
    its own lattice (the largest spacing up to `spacing` whose lattice it is on) that may
    stand in for it; (G, G) the binomial weights over the same neighbours, normalised)."""
    from scipy.sparse import csr_matrix

    h, w = shape
    g = len(points)
    xg, yg = texel[points] % w, texel[points] // w
    at = np.full(h * w, -1, np.int64)
    at[texel[points]] = np.arange(g)
    r = point_levels(xg, yg, spacing)
    reach = len(SMOOTH_TAPS) // 2
    offsets, cols, weights = [], [], []
    for dy in range(-reach, reach + 1):
        for dx in range(-reach, reach + 1):
            nx, ny = xg + dx * r, yg + dy * r
            inside = (nx >= 0) & (nx < w) & (ny >= 0) & (ny < h)
            n = np.where(inside, at[np.clip(ny, 0, h - 1) * w + np.clip(nx, 0, w - 1)], -1)
            ok = (n >= 0) if dx == dy == 0 else (n >= 0) & stands_in(  # itself: always
                points[np.maximum(n, 0)], points, chart, position, normal, radius)
            offsets.append((dx, dy))
            cols.append(np.where(ok, n, -1))
            weights.append(np.where(ok, float(SMOOTH_TAPS[dx + reach] * SMOOTH_TAPS[dy + reach]),
                                    0.0))
    wq = np.stack(weights, axis=1)
    wq /= wq.sum(axis=1, keepdims=True)  # w_q / W: the point itself is always among them
    col = np.stack(cols, axis=1)
    d = np.asarray(offsets, float)  # (K, 2)
    dbar = wq @ d  # (G, 2)
    # C from the raw moments (offsets of at most `reach`: nothing cancels badly), so that no
    # (G, K, 2) array is made: a 4096² atlas has millions of points
    spread = np.einsum("gk,ki,kj->gij", wq, d, d) - dbar[:, :, None] * dbar[:, None, :]
    lam, vec = np.linalg.eigh(spread)
    inv = np.where(lam >= MIN_SPREAD, 1.0 / np.maximum(lam, MIN_SPREAD), 0.0)
    u = np.einsum("gik,gk,gjk,gj->gi", vec, inv, vec, dbar)  # C^+ dbar
    slope = u @ d.T - np.sum(u * dbar, axis=1, keepdims=True)  # dbar^T C^+ (d_q - dbar)
    hat = wq * (1.0 - slope)
    rows = np.broadcast_to(np.arange(g)[:, None], col.shape)
    used = col >= 0
    return (csr_matrix((hat[used], (rows[used], col[used])), shape=(g, g)),
            csr_matrix((wq[used], (rows[used], col[used])), shape=(g, g)))
