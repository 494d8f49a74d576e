"""Real spherical harmonics Y_lm: indexing, the OpenCL evaluator and a float64 twin.

Convention (docs/conventions.md): orthonormal real SH, index k = l(l+1)+m, z the polar axis,
no Condon-Shortley phase; lmax = 2 is three.js `SphericalHarmonics3` term for term.
The recurrence itself is documented in kernels/sh_basis.cl.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from gi.core.errors import GiError
from gi.core.runtime import Runtime, get_program

LMAX_SUPPORTED = 8


def coeff_count(lmax: int) -> int:
    return (lmax + 1) ** 2


def sh_index(l: int, m: int) -> int:  # noqa: E741 (l is the band, as in the math)
    return l * (l + 1) + m


def band_of(lmax: int) -> np.ndarray:
    """band_of(lmax)[k] = l of coefficient k."""
    return np.repeat(np.arange(lmax + 1), 2 * np.arange(lmax + 1) + 1)


def check_lmax(lmax: int) -> int:
    if not isinstance(lmax, (int, np.integer)) or not 0 <= lmax <= LMAX_SUPPORTED:
        raise GiError(f"lmax {lmax} is out of range: use 0..{LMAX_SUPPORTED}")
    return int(lmax)


def check_directions(dirs: np.ndarray, what: str = "directions") -> np.ndarray:
    """(n, 3) float32 directions; zero-length or non-finite ones are refused."""
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    norm = np.linalg.norm(d, axis=1)
    if not np.all(np.isfinite(norm)) or np.any(norm == 0):
        raise GiError(f"{what}: zero-length or non-finite vectors have no direction")
    return np.ascontiguousarray(d, dtype=np.float32)


def eval_basis(rt: Runtime, dirs: np.ndarray, lmax: int) -> np.ndarray:
    """(n, K) float32 Y_k(dir) on the device; dirs need not be unit length."""
    lmax = check_lmax(lmax)
    d = check_directions(dirs)
    n = len(d)
    out = np.empty((n, coeff_count(lmax)), np.float32)
    if n == 0:
        return out
    prg = get_program(rt, "sh_basis.cl", {"SH_LMAX": lmax})
    mf = cl.mem_flags
    d_buf = cl.Buffer(rt.context, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=d)
    o_buf = cl.Buffer(rt.context, mf.WRITE_ONLY, out.nbytes)
    prg.sh_basis_eval(rt.queue, (n,), None, d_buf, np.uint32(n), o_buf)
    cl.enqueue_copy(rt.queue, out, o_buf)
    return out


def basis_f64(dirs: np.ndarray, lmax: int) -> np.ndarray:
    """(n, K) float64 Y_k(dir): the same recurrence vectorised in numpy (reference, baseline)."""
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    x, y, z = d.T
    out = np.empty((len(d), coeff_count(lmax)))
    cm, sm = np.ones_like(x), np.zeros_like(x)
    qmm = np.full_like(x, 0.5 / np.sqrt(np.pi))
    for m in range(lmax + 1):
        if m > 0:
            cm, sm = cm * x - sm * y, sm * x + cm * y
            qmm = qmm * np.sqrt((2 * m + 1) / (2 * m))
        q2, q1 = np.zeros_like(x), qmm
        for l in range(m, lmax + 1):  # noqa: E741
            if l == m:
                q = qmm
            elif l == m + 1:
                q = np.sqrt(2 * m + 3) * z * qmm
            else:
                a = np.sqrt((4 * l * l - 1) / (l * l - m * m))
                b = np.sqrt(((l - 1) ** 2 - m * m) / (4 * (l - 1) ** 2 - 1))
                q = a * (z * q1 - b * q2)
            if l > m:
                q2, q1 = q1, q
            if m == 0:
                out[:, sh_index(l, 0)] = q
            else:
                out[:, sh_index(l, m)] = np.sqrt(2) * q * cm
                out[:, sh_index(l, -m)] = np.sqrt(2) * q * sm
    return out
