"""Independent float64 references for the tests (scipy, closed forms)."""

import numpy as np
from scipy.special import sph_harm_y


def real_sh_scipy(dirs: np.ndarray, lmax: int) -> np.ndarray:
    """(n, K) real SH in gi's convention, built from scipy's complex Y_l^m (float64).

    scipy includes the Condon-Shortley phase (-1)^m; gi's basis does not, hence the factor.
    """
    d = np.asarray(dirs, float).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    theta = np.arctan2(np.hypot(d[:, 0], d[:, 1]), d[:, 2])  # accurate at the poles
    phi = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * np.pi)
    out = np.empty((len(d), (lmax + 1) ** 2))
    for l in range(lmax + 1):  # noqa: E741
        for m in range(-l, l + 1):
            y = sph_harm_y(l, abs(m), theta, phi)
            k = l * (l + 1) + m
            if m == 0:
                out[:, k] = y.real
            elif m > 0:
                out[:, k] = np.sqrt(2) * (-1) ** m * y.real
            else:
                out[:, k] = np.sqrt(2) * (-1) ** m * y.imag
    return out


def special_directions() -> np.ndarray:
    """Poles, axes, the equator and random directions: where recurrences tend to break."""
    axes = np.concatenate([np.eye(3), -np.eye(3)])
    near_pole = np.array([[1e-7, 0, 1], [0, -1e-7, -1], [1e-4, 1e-4, 1], [1, 1, 1e-7]])
    rng = np.random.default_rng(7)
    return np.concatenate([axes, near_pole, rng.normal(size=(500, 3))])


def raycast_radiance(tri_pos: np.ndarray, tri_uv: np.ndarray, two_sided: np.ndarray,
                     radiance: np.ndarray, origin, dirs: np.ndarray,
                     background: np.ndarray | None = None, chunk: int = 8192):
    """((n, 3) radiance seen from `origin` along unit `dirs`, (n,) how near each ray's lookup
    is to a tie), in float64 by brute force: every ray against every triangle
    (Moller-Trumbore), the nearest hit's lightmap texel (UVs in texels, nearest, clamped to
    the image) of the radiance image (H, W, 3); the back of a one-sided triangle black; a miss
    `background` (default black). No BVH, no float32: an independent reference for a probe's
    capture. The tie margin is the smaller of the hit's distance to its triangle's edges (in
    barycentrics) and of its lightmap coordinates' distance to a texel border (in texels): where
    it is tiny, a float32 caster may rightly pick the neighbour (inf for a miss)."""
    o = np.asarray(origin, float)
    a = tri_pos[:, 0].astype(float)
    e1, e2 = tri_pos[:, 1] - a, tri_pos[:, 2] - a
    face = np.cross(e1, e2)
    h, w = radiance.shape[:2]
    out = np.zeros((len(dirs), 3))
    margin = np.full(len(dirs), np.inf)
    if background is not None:
        out[:] = background
    for s in range(0, len(dirs), chunk):
        d = dirs[s:s + chunk].astype(float)
        p = np.cross(d[:, None, :], e2[None])  # (n, F, 3)
        det = np.einsum("fk,nfk->nf", e1, p)
        ok = np.abs(det) > 1e-300
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tv = o - a  # (F, 3)
        u = np.einsum("fk,nfk->nf", tv, p) * inv
        q = np.cross(tv, e1)  # (F, 3)
        v = np.einsum("nk,fk->nf", d, q) * inv
        t = np.einsum("fk,fk->f", e2, q)[None] * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
        t = np.where(hit, t, np.inf)
        tri = np.argmin(t, axis=1)
        rows = np.nonzero(np.isfinite(t[np.arange(len(d)), tri]))[0]
        tri = tri[rows]
        uu, vv = u[rows, tri], v[rows, tri]
        st = tri_uv[tri, 0] * (1 - uu - vv)[:, None] + tri_uv[tri, 1] * uu[:, None] \
            + tri_uv[tri, 2] * vv[:, None]
        x = np.clip(np.floor(st[:, 0]).astype(int), 0, w - 1)
        y = np.clip(np.floor(st[:, 1]).astype(int), 0, h - 1)
        front = np.einsum("nk,nk->n", face[tri], d[rows]) < 0
        seen = np.where((front | (two_sided[tri] > 0))[:, None], radiance[y, x], 0.0)
        out[s + rows] = seen
        border = np.abs(st - np.round(st)).min(axis=1)
        margin[s + rows] = np.minimum(np.minimum(np.minimum(uu, vv), 1 - uu - vv), border)
    return out, margin
