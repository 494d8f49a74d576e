"""Y_lm: the float32 recurrence kernel against scipy's float64 real SH, every lmax 0..8."""

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.sh.basis import LMAX_SUPPORTED, basis_f64, eval_basis

from references import real_sh_scipy, special_directions


@pytest.mark.parametrize("lmax", range(LMAX_SUPPORTED + 1))
def test_kernel_matches_scipy(rt, lmax):
    d = special_directions()
    ref = real_sh_scipy(d, lmax)
    # 1e-5 absolute (the bound): |Y_lm| <= sqrt((2l+1)/4pi) < 1.2 and the recurrence
    # takes ~2 l float32 operations per value, so ~1e-6 is expected.
    assert np.abs(eval_basis(rt, d, lmax) - ref).max() < 1e-5


def test_float64_twin_matches_scipy():
    d = special_directions()
    assert np.abs(basis_f64(d, 8) - real_sh_scipy(d, 8)).max() < 1e-12


def test_lmax2_is_threejs_sphericalharmonics3(rt):
    # three.js SphericalHarmonics3.getBasisAt, term for term.
    d = np.random.default_rng(3).normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    x, y, z = d.T
    three = np.stack([
        0.282095 * np.ones_like(x),
        0.488603 * y, 0.488603 * z, 0.488603 * x,
        1.092548 * x * y, 1.092548 * y * z, 0.315392 * (3 * z * z - 1),
        1.092548 * x * z, 0.546274 * (x * x - y * y),
    ], axis=1)
    # three.js rounds its constants to 6 digits: 1e-6 relative of |Y| <= 1.1 plus float32.
    assert np.abs(eval_basis(rt, d, 2) - three).max() < 3e-6


def test_unnormalised_directions_are_normalised(rt):
    d = np.array([[0.0, 0.0, 5.0], [3.0, 4.0, 0.0]])
    assert np.allclose(eval_basis(rt, d, 4), eval_basis(rt, d / np.linalg.norm(d, axis=1)[:, None], 4),
                       atol=1e-6)


@pytest.mark.parametrize("lmax", [-1, 9, 100])
def test_lmax_out_of_range(rt, lmax):
    with pytest.raises(GiError, match="lmax"):
        eval_basis(rt, np.ones((1, 3)), lmax)


def test_zero_or_nan_direction_refused(rt):
    for bad in ([0.0, 0.0, 0.0], [np.nan, 0.0, 1.0], [np.inf, 0.0, 0.0]):
        with pytest.raises(GiError, match="direction"):
            eval_basis(rt, np.array([bad]), 2)
