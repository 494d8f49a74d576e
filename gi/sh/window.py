"""Deringing windows for truncated SH irradiance.

Truncating at lmax rings (Gibbs): a bright sun gives negative irradiance on the far side.
A window scales band l by w_l. All windows here are one family with a width h (> 0):

- ``none``:    w_l = 1
- ``hann``:    w_l = (1 + cos(pi l / h)) / 2 for l < h, else 0      (default h = lmax + 1)
- ``lanczos``: w_l = sinc(l / h) = sin(pi l / h) / (pi l / h) for l < h, else 0
- ``auto``:    the mildest Hann window (largest h, by bisection on 1/h) that keeps E(n) >= 0 on a
  dense set of normals for the given coefficients. h -> 1 keeps only band 0, where E >= 0 holds
  for any non-negative input, so a width is always found, at any lmax.
"""

from __future__ import annotations

import numpy as np

from gi.core.errors import GiError
from gi.sh.basis import basis_f64
from gi.sh.irradiance import irradiance_coeffs

WINDOWS = ("none", "hann", "lanczos", "auto")


def hann(lmax: int, width: float | None = None) -> np.ndarray:
    h = float(lmax + 1 if width is None else width)
    l = np.arange(lmax + 1)  # noqa: E741
    return np.where(l < h, 0.5 * (1.0 + np.cos(np.pi * np.minimum(l / h, 1.0))), 0.0)


def lanczos(lmax: int, width: float | None = None) -> np.ndarray:
    h = float(lmax + 1 if width is None else width)
    l = np.arange(lmax + 1)  # noqa: E741
    return np.where(l < h, np.sinc(l / h), 0.0)


def fibonacci_sphere(count: int) -> np.ndarray:
    """(count, 3) nearly uniform unit vectors (the 'dense set of normals' of `auto`)."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    phi = np.pi * (1.0 + 5**0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def min_irradiance(coeffs: np.ndarray, lmax: int, window: np.ndarray, basis: np.ndarray) -> float:
    """min over normals and channels of E(n) relative to the mean of E, for coefficients L_lm."""

    e = basis @ irradiance_coeffs(coeffs, lmax, window)
    scale = max(float(np.abs(e).mean()), 1e-300)
    return float(e.min() / scale)


def auto_window(coeffs: np.ndarray, lmax: int, normals: int = 4096) -> tuple[np.ndarray, float]:
    """(w_l, width) of the mildest Hann window keeping E(n) >= 0 (width inf: no window)."""

    basis = basis_f64(fibonacci_sphere(normals), lmax)
    tol = -1e-6  # E may touch zero (a black hemisphere) within float rounding
    if min_irradiance(coeffs, lmax, np.ones(lmax + 1), basis) >= tol:
        return np.ones(lmax + 1), float("inf")
    lo, hi = 0.0, 1.0  # x = 1/h: x = 1 keeps band 0 only, which is never negative
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if min_irradiance(coeffs, lmax, hann(lmax, 1.0 / mid), basis) >= tol:
            hi = mid
        else:
            lo = mid
    return hann(lmax, 1.0 / hi), 1.0 / hi


def window_weights(name: str, lmax: int, coeffs: np.ndarray | None = None
                   ) -> tuple[np.ndarray, str]:
    """(w_l, description) of a named window; `auto` needs the coefficients it must keep >= 0."""
    if name == "none":
        return np.ones(lmax + 1), "none"
    if name == "hann":
        return hann(lmax), f"hann (width {lmax + 1})"
    if name == "lanczos":
        return lanczos(lmax), f"lanczos (width {lmax + 1})"
    if name == "auto":
        if coeffs is None:
            raise GiError("the auto window needs coefficients to test")
        w, width = auto_window(coeffs, lmax)
        return w, "auto: none" if np.isinf(width) else f"auto: hann (width {width:.3f})"
    raise GiError(f"unknown window {name!r}: use one of {', '.join(WINDOWS)}")
