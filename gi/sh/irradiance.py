"""Irradiance from SH coefficients: Â_l, the A_lm table (paper eq. 9) and E(n) (paper eq. 8).

    E(n) = sum_lm L_lm A_lm(n)                                          (eq. 8)
    A_lm(n) = sum_i Y_lm(i) max(n . omega(i), 0) d omega(i)             (eq. 9, numerical)
            -> Â_l Y_lm(n) as the environment resolution grows          (Funk-Hecke, analytic)

The A_lm table is stored on a dual-paraboloid normal map of 2 x M x M texels (the layout of
`Layout("paraboloid", M)`), planar (K, 2M^2); `pack_rgba` packs it four coefficients per RGBA
texel for the viewer (paper §5.2.1, but float and without the paper's 0..255 bias).
"""

from __future__ import annotations

from math import factorial, pi

import numpy as np
import pyopencl as cl

from gi.core.runtime import Runtime, check_allocation, device_buffer, get_program, to_device
from gi.envmap.layout import Layout
from gi.sh.basis import band_of, basis_f64, check_directions, check_lmax, coeff_count
from gi.sh.tables import layout_defines, ylm_dw_table


def clamped_cosine(l: int) -> float:  # noqa: E741
    """Â_l, the SH coefficient of max(cos theta, 0) (Ramamoorthi-Hanrahan 2001, eq. 8)."""
    if l == 0:
        return pi
    if l == 1:
        return 2 * pi / 3
    if l % 2:
        return 0.0
    h = l // 2
    return 2 * pi * (-1) ** (h - 1) / ((l + 2) * (l - 1)) * factorial(l) / (
        2**l * factorial(h) ** 2
    )


def clamped_cosine_per_coeff(lmax: int) -> np.ndarray:
    """(K,) Â_l(k) for every coefficient index k."""
    return np.array([clamped_cosine(int(l)) for l in band_of(lmax)])


def irradiance_coeffs(coeffs: np.ndarray, lmax: int, window: np.ndarray | None = None):
    """(K, 3) e_k = w_l Â_l L_k, so that E(n) = sum_k e_k Y_k(n)."""
    w = np.ones(lmax + 1) if window is None else np.asarray(window, float)
    scale = clamped_cosine_per_coeff(lmax) * w[band_of(lmax)]
    return np.asarray(coeffs, float).reshape(-1, 3) * scale[:, None]


# Filament's 9 polynomials (cmgen --sh-shader, libs/ibl CubemapSH::renderPreScaledSH3Bands) in
# gi's k order, and the constant of gi's orthonormal Y_k that each one carries
FILAMENT_POLYNOMIALS = ("1", "y", "z", "x", "y*x", "y*z", "3*z*z - 1", "z*x", "x*x - y*y")
_Y_CONSTANT = np.array([0.5 / np.sqrt(pi), *[np.sqrt(3 / (4 * pi))] * 3,
                        np.sqrt(15 / (4 * pi)), np.sqrt(15 / (4 * pi)), np.sqrt(5 / (16 * pi)),
                        np.sqrt(15 / (4 * pi)), np.sqrt(15 / (16 * pi))])


def filament_prescaled(coeffs: np.ndarray) -> np.ndarray:
    """(9, 3) gi's radiance L_lm (lmax >= 2, the first nine used) in the pre-scaled form
    Filament's shaders take: sum_i sh_i P_i(n) = E(n) / pi with P_i the FILAMENT_POLYNOMIALS,
    i.e. sh_i = Â_l c_i L_i / pi (c_i: Y_i = c_i P_i); Filament's own Condon-Shortley signs
    cancel between its projection and its reconstruction, so none appear here."""
    c = np.asarray(coeffs, float).reshape(-1, 3)[:9]
    if len(c) < 9:
        raise ValueError("Filament's form needs lmax >= 2 (nine coefficients)")
    return c * (clamped_cosine_per_coeff(2) * _Y_CONSTANT / pi)[:, None]


def irradiance(rt: Runtime, coeffs: np.ndarray, lmax: int, normals: np.ndarray,
               window: np.ndarray | None = None) -> np.ndarray:
    """(n, 3) float32 E(n) at each normal from radiance coefficients L_lm (eq. 8)."""
    lmax = check_lmax(lmax)
    d = check_directions(normals, "normals")
    out = np.empty((len(d), 3), np.float32)
    if len(d) == 0:
        return out
    e = irradiance_coeffs(coeffs, lmax, window).astype(np.float32)
    prg = get_program(rt, "sh_irradiance.cl", {"SH_LMAX": lmax})
    o_buf = device_buffer(rt, out.nbytes)
    prg.irradiance_eval(rt.queue, (len(d),), None, to_device(rt, d), np.uint32(len(d)),
                        to_device(rt, e), o_buf)
    cl.enqueue_copy(rt.queue, out, o_buf)
    return out


def irradiance_f64(coeffs: np.ndarray, lmax: int, normals: np.ndarray,
                   window: np.ndarray | None = None) -> np.ndarray:
    """float64 numpy twin of `irradiance`."""

    return basis_f64(normals, lmax) @ irradiance_coeffs(coeffs, lmax, window)


def alm_table_analytic(rt: Runtime, m: int, lmax: int) -> np.ndarray:
    """(K, 2M^2) A_lm(n) = Â_l Y_lm(n) over the normal map."""
    lmax = check_lmax(lmax)
    normal_map = Layout("paraboloid", m)
    k, count = coeff_count(lmax), normal_map.texel_count
    check_allocation(rt, 4 * k * count, "the A_lm normal-map size")
    prg = get_program(rt, "sh_irradiance.cl", {"SH_LMAX": lmax})
    out = np.empty((k, count), np.float32)
    buf = device_buffer(rt, out.nbytes)
    ahat = to_device(rt, clamped_cosine_per_coeff(lmax).astype(np.float32))
    prg.alm_analytic(rt.queue, (count,), None, np.uint32(m), ahat, buf)
    cl.enqueue_copy(rt.queue, out, buf)
    return out


def alm_table_numeric(rt: Runtime, m: int, lmax: int, env: Layout) -> np.ndarray:
    """(K, 2M^2) A_lm(n) by the paper's eq. 9, summed over every texel of layout `env`."""
    lmax = check_lmax(lmax)
    tables = ylm_dw_table(rt, env, lmax)
    k, count = coeff_count(lmax), 2 * m * m
    check_allocation(rt, 4 * k * count, "the A_lm normal-map size")
    prg = get_program(rt, "sh_irradiance.cl", layout_defines(env, lmax))
    out = np.empty((k, count), np.float32)
    buf = device_buffer(rt, out.nbytes)
    prg.alm_numeric(rt.queue, (count,), None, np.uint32(m), to_device(rt, tables.ylm_dw),
                    to_device(rt, tables.dirs), np.uint32(env.texel_count), buf)
    cl.enqueue_copy(rt.queue, out, buf)
    return out


def pack_rgba(alm: np.ndarray, m: int) -> np.ndarray:
    """(ceil(K/4) * M, 2M, 4) float32 texture: group g of four coefficients in rows gM..gM+M-1,
    the +Z side of the normal map left of the -Z side (paper §5.2.1's four segments, in float)."""
    k = alm.shape[0]
    groups = -(-k // 4)
    padded = np.zeros((groups * 4, 2, m, m), np.float32)
    padded[:k] = alm.reshape(k, 2, m, m)
    # (group, channel, side, row, col) -> (group, row, side, col, channel)
    tex = padded.reshape(groups, 4, 2, m, m).transpose(0, 3, 2, 4, 1)
    return np.ascontiguousarray(tex.reshape(groups * m, 2 * m, 4))
