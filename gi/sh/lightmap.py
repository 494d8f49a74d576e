"""Directional lightmaps: each texel's incident radiance as L1 SH (paper eqs. 6-8, l <= 1).

Convention (docs/conventions.md): gi.sh.basis's real SH, coefficient k = l(l+1)+m, world axes,
one set per colour: L00, L1-1 (along y), L10 (z), L11 (x); Y00 = 1 / (2 sqrt(pi)) and
Y1m(w) = C1 (w_y, w_z, w_x), C1 = sqrt(3 / (4 pi)).

The bake measures the irradiance vector V = integral L(w) w dw over the texel's hemisphere
(kernels/gather.cl, direct.cl), whose projection onto Y1m is exact: L1m = C1 V_m. L00 is then
set from the texel's flat irradiance E at its own normal n, so that eq. 8 gives E back there:

    E(n') = A0 Y00 L00 + A1 sum_m Y1m(n') L1m = pi Y00 L00 + (n' . V) / 2        (eq. 8, l <= 1)
    L00  := (E - (n . V) / 2) / (pi Y00)

(the true L00 = Y00 integral L dw would give E(n) = integral L / 4 + E / 2, which is E only
for light spread evenly over the hemisphere). For a uniform sky over the texel's plane this
reconstruction is exact for every n'; a single sun is off by at most |n . l - n' . l| I / 2.

MonoSH keeps L00 per colour and the L1 of luminance alone, which each colour takes in
proportion to its L00 (half the numbers: 6 a texel instead of 12). The bake splits luminance's
SH between the colours by their share of E, so that it too gives E back at the own normal.
"""

from __future__ import annotations

import numpy as np

from gi.core.color import LUMINANCE

Y00 = 0.5 / np.sqrt(np.pi)
C1 = np.sqrt(3.0 / (4.0 * np.pi))
L1_AXES = (1, 2, 0)  # L1-1, L10, L11: the y, z and x components
MODES = ("none", "sh", "monosh")
# lightmap_sh.exr's channels, EXR layers named after the coefficients (m = -1 spelt "m1")
COEFFICIENTS = ("L00", "L1m1", "L10", "L11")
SH_CHANNELS = tuple(f"{c}.{rgb}" for c in COEFFICIENTS for rgb in "RGB")
MONOSH_CHANNELS = ("L00.R", "L00.G", "L00.B", "L1m1.Y", "L10.Y", "L11.Y")


def sh_from_vector(irradiance: np.ndarray, normal: np.ndarray, vector: np.ndarray,
                   mono: bool = False) -> np.ndarray:
    """(..., 4, 3) L1 SH per colour from the flat E (..., 3) at unit normals (..., 3) and the
    irradiance vector (..., 3 axes, 3 colours). `mono`: MonoSH's, each colour a share
    s_c = E_c / E_lum of luminance's SH (so that it is exact at n as well, and to_mono loses
    nothing)."""
    v = np.asarray(vector, np.float64)
    e = np.asarray(irradiance, np.float64)
    n = np.asarray(normal, np.float64)
    if mono:
        e_lum, v_lum = e @ LUMINANCE, v @ LUMINANCE
        share = np.where(e_lum[..., None] > 0, e / np.where(e_lum > 0, e_lum, 1.0)[..., None],
                         0.0)
        lum = sh_from_vector(e_lum[..., None], n, v_lum[..., None]).astype(np.float64)
        return (lum * share[..., None, :]).astype(np.float32)
    n_dot_v = np.einsum("...a,...ac->...c", n, v)
    sh = np.empty(v.shape[:-2] + (4, 3))
    sh[..., 0, :] = (e - 0.5 * n_dot_v) / (np.pi * Y00)
    sh[..., 1:, :] = C1 * v[..., L1_AXES, :]
    return sh.astype(np.float32)


def vector_of(sh: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the irradiance vector V (axis, colour) that L1 SH (..., 4, 3) holds."""
    v = np.empty(sh.shape[:-2] + (3, 3), np.float64)
    v[..., list(L1_AXES), :] = np.asarray(sh[..., 1:, :], np.float64) / C1
    return v


def irradiance(sh: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(..., 3) E for unit normals (...,3) by eq. 8 in l <= 1 (linear), clamped at 0."""
    sh = np.asarray(sh, np.float64)
    e = np.pi * Y00 * sh[..., 0, :] + 0.5 * np.einsum(
        "...a,...ac->...c", np.asarray(normal, np.float64), vector_of(sh))
    return np.maximum(e, 0.0)


def irradiance_nonlinear(sh: np.ndarray, normal: np.ndarray,
                         own_normal: np.ndarray) -> np.ndarray:
    """(..., 3) E for unit normals by the non-linear L1 reconstruction (Hazel, Geomerics 2014:
    a lobe (a + (1 - a)(p + 1) q^p) about V's direction, q = (1 + n . d) / 2, whose mean over
    the sphere is eq. 8's and whose sharpness p = 1 + 2r follows r = |V / 2| / (2 E0), 1 for a
    delta), scaled so that at the texel's `own_normal` it is the flat E (as the linear one).
    Sharper than eq. 8 under a sun; less exact than it under a sky (docs/conventions.md)."""
    sh = np.asarray(sh, np.float64)
    v = vector_of(sh)
    e0 = np.pi * Y00 * sh[..., 0, :]  # eq. 8's mean over the sphere of normals
    length = np.linalg.norm(v, axis=-2)  # (..., 3) per colour
    d = v / np.maximum(length, 1e-300)[..., None, :]
    r = np.clip(0.25 * length / np.maximum(e0, 1e-300), 0.0, 1.0)
    r = np.where(e0 > 0, r, 0.0)
    p, a = 1 + 2 * r, (1 - r) / (1 + r)

    def lobe(n):
        q = 0.5 * (1 + np.einsum("...a,...ac->...c", np.asarray(n, np.float64), d))
        return a + (1 - a) * (p + 1) * np.clip(q, 0, 1) ** p

    own = irradiance(sh, own_normal)
    at_own = lobe(own_normal)
    return np.where(at_own > 0, own * lobe(normal) / np.maximum(at_own, 1e-300), 0.0)


def coefficient_groups(sh: np.ndarray, mode: str) -> list[tuple[str, np.ndarray]]:
    """(name, (..., 3)) the groups of three numbers a texture each carries: L00, L1m1, L10, L11
    (a colour each) for sh; L00 (a colour each) and L1 (luminance's L1m1, L10, L11) for
    monosh."""
    if mode == "monosh":
        mono = to_mono(sh)
        return [("L00", mono[..., :3]), ("L1", mono[..., 3:])]
    return [(name, sh[..., k, :]) for k, name in enumerate(COEFFICIENTS)]


def to_mono(sh: np.ndarray) -> np.ndarray:
    """(..., 6) MonoSH: L00 per colour, then the L1 (y, z, x order) of luminance."""
    sh = np.asarray(sh, np.float32)
    return np.concatenate([sh[..., 0, :], sh[..., 1:, :] @ LUMINANCE.astype(np.float32)],
                          axis=-1)


def from_mono(mono: np.ndarray) -> np.ndarray:
    """(..., 4, 3) L1 SH from MonoSH (..., 6): each colour's L1 is luminance's scaled by its
    share of L00 (L00's luminance 0: no direction)."""
    mono = np.asarray(mono, np.float64)
    l0 = mono[..., :3]
    lum0 = l0 @ LUMINANCE
    share = np.where(lum0[..., None] > 0, l0 / np.where(lum0 > 0, lum0, 1.0)[..., None], 0.0)
    sh = np.empty(mono.shape[:-1] + (4, 3))
    sh[..., 0, :] = l0
    sh[..., 1:, :] = mono[..., 3:, None] * share[..., None, :]
    return sh.astype(np.float32)
