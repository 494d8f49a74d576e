"""Irradiance E(n) = sum L_lm A_lm(n) (eq. 8, 9) against the brief's closed forms."""

from math import pi

import numpy as np
import pytest
from numpy.polynomial.legendre import legval

from gi.envmap.layout import Layout, directions, solid_angles
from gi.envmap.load import sky
from gi.sh.basis import band_of, basis_f64, coeff_count, eval_basis
from gi.sh.irradiance import (alm_table_analytic, alm_table_numeric, clamped_cosine, irradiance,
                              irradiance_f64, pack_rgba)
from gi.sh.project import project
from gi.sh.window import fibonacci_sphere

NORMALS = fibonacci_sphere(2000)


def test_clamped_cosine_values():
    assert clamped_cosine(0) == pytest.approx(pi)
    assert clamped_cosine(1) == pytest.approx(2 * pi / 3)
    assert clamped_cosine(2) == pytest.approx(pi / 4)
    assert clamped_cosine(4) == pytest.approx(-pi / 24)
    assert clamped_cosine(6) == pytest.approx(pi / 64)
    assert all(clamped_cosine(l) == 0 for l in (3, 5, 7))  # noqa: E741


def test_clamped_cosine_is_the_projection_of_max_cos():
    # Â_l = 2 pi integral_0^1 P_l(x) x dx, by Gauss-Legendre (exact for polynomials).
    x, w = np.polynomial.legendre.leggauss(40)
    x, w = 0.5 * (x + 1), 0.5 * w
    for l in range(9):  # noqa: E741
        p = legval(x, np.eye(9)[l])
        assert 2 * pi * np.sum(w * p * x) == pytest.approx(clamped_cosine(l), abs=1e-13)


def test_ramamoorthi_hanrahan_constants(rt):
    y = eval_basis(rt, np.array([[1.0, 0, 0], [0, 0, 1.0]]), 2).astype(float)
    a0, a1, a2 = clamped_cosine(0), clamped_cosine(1), clamped_cosine(2)
    c1 = a2 * y[0, 8]  # Y_22(x) = 0.546274
    c2 = a1 * y[0, 3] / 2  # Y_11(x) = 0.488603
    c3 = a2 * (y[1, 6] - y[0, 6])  # Y_20: 0.315392 (3 z^2 - 1)
    c4 = a0 * y[0, 0]
    c5 = -a2 * y[0, 6]
    expected = [0.429043, 0.511664, 0.743125, 0.886227, 0.247708]
    assert np.allclose([c1, c2, c3, c4, c5], expected, atol=1e-6)


def _quadrature_bound(n: int, lmax: int, radiance: float) -> float:
    """Bound on |E - exact| from the layout's midpoint quadrature (see test_sh_project):
    |L_lm| error <= h^2/24 l(l+1) sqrt(4pi) L per coefficient, h = pi/n, through
    sum_l |Â_l| (2l+1) sqrt((2l+1)/4pi)."""
    total = 0.0
    for l in range(1, lmax + 1):  # noqa: E741
        b = (pi / n) ** 2 / 24 * l * (l + 1) * np.sqrt(4 * pi) * radiance
        total += abs(clamped_cosine(l)) * (2 * l + 1) * b * np.sqrt((2 * l + 1) / (4 * pi))
    return total + 1e-6 * pi * radiance


@pytest.mark.parametrize("kind", ["paraboloid", "cube", "equirect"])
def test_uniform_environment_gives_pi_L(rt, kind):
    layout = Layout(kind, 64)
    env = np.full((layout.texel_count, 3), 1.5, np.float32)
    c = project(rt, env, layout, 4)
    e = irradiance(rt, c, 4, NORMALS)
    assert np.abs(e - pi * 1.5).max() <= _quadrature_bound(64, 4, 1.5)


def test_upper_hemisphere_sky(rt):
    # E(n) = pi L (1 + n_y) / 2 is linear in n: it lives in bands 0 and 1 alone (the step's
    # even bands above 0 vanish, its odd ones above 1 meet Â_l = 0). So lmax 0 errs by pi L/2
    # at the poles and every lmax >= 1 is exact up to the layout's quadrature error.
    layout = Layout("equirect", 256)
    env = sky(layout, zenith=(1, 1, 1), horizon=(1, 1, 1), ground=(0, 0, 0))
    exact = pi * (1 + NORMALS[:, 1]) / 2
    for lmax in range(9):
        c = project(rt, env.texels, layout, lmax)
        err = np.abs(irradiance(rt, c, lmax, NORMALS)[:, 0] - exact).max()
        if lmax == 0:
            assert err == pytest.approx(pi / 2 * np.abs(NORMALS[:, 1]).max(), rel=1e-4)
        else:
            assert err <= _quadrature_bound(256, lmax, 1.0)


@pytest.mark.parametrize("lmax", [2, 4, 8])
def test_single_texel_sun_matches_its_sh_truncation(rt, lmax):
    # A sun in one texel t: L_lm = Ls Y_lm(w_t) dw_t, so by the addition theorem
    # E_lmax(n) = I sum_l Â_l (2l+1)/(4 pi) P_l(n . w_t), I = Ls dw_t. 1e6 x the sky.
    layout = Layout("paraboloid", 128)
    env = np.full((layout.texel_count, 3), 1.0, np.float32)
    t = 5000
    env[t] = 1e6
    d = directions(layout)[t]
    irr_sun = (1e6 - 1.0) * solid_angles(layout)[t]
    c = project(rt, env, layout, lmax)
    got = irradiance(rt, c, lmax, NORMALS)[:, 0]
    coef = [clamped_cosine(l) * (2 * l + 1) / (4 * pi) for l in range(lmax + 1)]  # noqa: E741
    exact = irr_sun * legval(NORMALS @ d, coef) + pi * 1.0
    scale = irr_sun * sum(abs(a) for a in coef)
    # float32 relative error of the sums (1e-5, as projected) plus the sky's quadrature error
    assert np.abs(got - exact).max() <= 1e-5 * scale + _quadrature_bound(128, lmax, 1.0)


def test_sun_truncation_converges_to_clamped_cosine():
    # E_lmax(n) -> I max(n.d, 0) in L2 over the sphere as lmax grows (odd bands beyond 1 vanish).
    x, w = np.polynomial.legendre.leggauss(200)
    target = np.maximum(x, 0)
    errs = []
    for lmax in (2, 4, 6, 8):
        coef = [clamped_cosine(l) * (2 * l + 1) / (4 * pi) for l in range(lmax + 1)]  # noqa: E741
        errs.append(np.sqrt(np.sum(w * (legval(x, coef) - target) ** 2)))
    assert all(b < a for a, b in zip(errs, errs[1:]))


def test_irradiance_kernel_matches_float64(rt):
    c = np.random.default_rng(4).normal(size=(coeff_count(8), 3))
    got = irradiance(rt, c, 8, NORMALS)
    ref = irradiance_f64(c, 8, NORMALS)
    assert np.abs(got - ref).max() < 1e-5 * np.abs(c).sum() * 1.2


def test_numeric_alm_converges_to_analytic(rt):
    # The paper's eq. 9 (a sum over environment texels) approaches Â_l Y_lm(n).
    m, lmax = 8, 4
    analytic = alm_table_analytic(rt, m, lmax).astype(float)
    errors = []
    for n in (8, 16, 32, 64):
        numeric = alm_table_numeric(rt, m, lmax, Layout("paraboloid", n)).astype(float)
        errors.append(np.abs(numeric - analytic).max())
    assert all(b < 0.6 * a for a, b in zip(errors, errors[1:]))  # O(h^1.5) or better
    assert errors[-1] < 2e-3


def test_analytic_alm_is_ahat_times_basis(rt):
    m, lmax = 16, 3
    alm = alm_table_analytic(rt, m, lmax)
    ahat = np.array([clamped_cosine(int(l)) for l in band_of(lmax)])
    ref = (basis_f64(directions(Layout("paraboloid", m)), lmax) * ahat).T
    assert np.abs(alm - ref).max() < 1e-5 * pi


def test_pack_rgba_layout():
    m, k = 3, 9
    alm = np.arange(k * 2 * m * m, dtype=np.float32).reshape(k, 2 * m * m)
    tex = pack_rgba(alm, m)
    assert tex.shape == (3 * m, 2 * m, 4)
    cube = alm.reshape(k, 2, m, m)
    # group 1 (coefficients 4..7), back side, row 2, column 1
    assert np.array_equal(tex[m + 2, m + 1], cube[4:8, 1, 2, 1])
    # coefficient 8 sits in group 2's red channel; the padding is zero
    assert tex[2 * m, 0, 0] == cube[8, 0, 0, 0] and np.all(tex[2 * m:, :, 1:] == 0)


def test_filament_prescaled_form_gives_irradiance_over_pi():
    """Filament's shader evaluates sum_i sh_i P_i(n) with bare polynomials and expects
    E(n) / pi: the conversion must give that for any coefficients at any normal."""
    from gi.sh.irradiance import FILAMENT_POLYNOMIALS, filament_prescaled, irradiance_f64

    rng = np.random.default_rng(11)
    coeffs = rng.normal(size=(9, 3))
    n = rng.normal(size=(500, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    x, y, z = n.T
    poly = np.stack([eval(p, {"x": x, "y": y, "z": z}) * np.ones_like(x)
                     for p in FILAMENT_POLYNOMIALS], 1)
    e_over_pi = poly @ filament_prescaled(coeffs)
    np.testing.assert_allclose(e_over_pi, irradiance_f64(coeffs, 2, n) / np.pi, rtol=1e-12,
                               atol=1e-12)
