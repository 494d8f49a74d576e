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
