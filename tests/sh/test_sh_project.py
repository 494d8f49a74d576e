"""L_lm projection (eq. 6): float32 device reduction against float64, both methods."""

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.envmap.layout import Layout, directions, solid_angles
from gi.sh.basis import basis_f64
from gi.sh.project import Projector, project, project_f64


def _condition(texels, layout, lmax):
    """sum_i |L_i Y_k(i)| dw_i per (k, channel): the scale a sum's rounding error is relative to."""
    w = np.abs(np.asarray(texels, float)) * solid_angles(layout)[:, None]
    return np.abs(basis_f64(directions(layout), lmax)).T @ w


@pytest.mark.parametrize("method", ["onthefly", "table"])
@pytest.mark.parametrize("bright", [1.0, 1e6])
def test_2x512_paraboloid_matches_float64(rt, method, bright):
    layout = Layout("paraboloid", 512)
    rng = np.random.default_rng(11)
    texels = rng.random((layout.texel_count, 3)).astype(np.float32)
    texels[rng.integers(layout.texel_count)] *= bright  # one texel 1e6 x the rest
    ref = project_f64(texels, layout, 4)
    got = Projector(rt, layout, 4, method).project(texels)
    # 1e-5 relative (the bound) to the sum's own scale. Inputs are the same float32
    # texels; the reference uses exact float64 dw, so this also bounds the tables' error.
    assert np.all(np.abs(got - ref) <= 1e-5 * _condition(texels, layout, 4))


def test_table_and_onthefly_agree(rt):
    layout = Layout("cube", 32)
    texels = np.random.default_rng(2).random((layout.texel_count, 3)).astype(np.float32)
    a = project(rt, texels, layout, 8, "table")
    b = project(rt, texels, layout, 8, "onthefly")
    # Same directions and dw code; only the order of one multiply differs.
    assert np.all(np.abs(a - b) <= 1e-6 * _condition(texels, layout, 8))


@pytest.mark.parametrize("kind", ["paraboloid", "cube", "equirect"])
def test_uniform_environment_has_only_l0(rt, kind):
    layout = Layout(kind, 64)
    radiance = np.array([0.5, 1.0, 2.0])
    texels = np.tile(radiance, (layout.texel_count, 1)).astype(np.float32)
    c = project(rt, texels, layout, 4)
    # L_00 = L * sqrt(4 pi); dw sums to 4 pi within 1e-6.
    assert np.allclose(c[0], radiance * np.sqrt(4 * np.pi), rtol=2e-6)
    # Higher bands vanish up to the texel-centre quadrature error of integral Y_lm dw: the
    # midpoint rule errs by ~ h^2/24 |Laplacian Y| = h^2/24 l(l+1) |Y| per unit solid angle,
    # with h <= pi/N the texel's angular width and integral |Y| dw <= sqrt(4 pi).
    from gi.sh.basis import band_of

    l = band_of(4)[1:, None]  # noqa: E741
    bound = (np.pi / 64) ** 2 / 24 * l * (l + 1) * np.sqrt(4 * np.pi) * radiance
    assert np.all(np.abs(c[1:]) <= bound)


def test_band_limited_function_is_recovered(rt):
    # A radiance that is exactly a combination of Y_k (k < 9) projects back onto itself, to the
    # quadrature error of the layout (Gram matrix off by < 1e-3 at N = 64, see the layout tests).
    layout = Layout("equirect", 128)
    truth = np.random.default_rng(5).normal(size=(9, 3))
    texels = basis_f64(directions(layout), 2) @ truth
    c = project(rt, texels.astype(np.float32), layout, 2)
    assert np.abs(c - truth).max() < 1e-3 * np.abs(truth).max()


def test_wrong_texel_count_refused(rt):
    with pytest.raises(GiError, match="texels"):
        project(rt, np.zeros((10, 3), np.float32), Layout("cube", 4), 2)


def test_unknown_method_refused(rt):
    with pytest.raises(GiError, match="method"):
        Projector(rt, Layout("cube", 4), 2, "magic")


_PATHS = [(kind, n, path) for kind, n in (("paraboloid", 64), ("cube", 40), ("equirect", 52))
          for path in ("simd", "scalar", "workgroup")
          if path != "simd" or (2 * n if kind == "equirect" else n) % 8 == 0]


@pytest.mark.parametrize("kind,n,path", _PATHS)
def test_every_reduction_path_agrees(rt, kind, n, path):
    # The CPU's float8 path (rows of a multiple of 8 texels), the scalar strided path and the
    # GPU's local-memory tree all give the float64 answer.
    from gi.sh.project import Launch

    layout = Layout(kind, n)
    launch = {"simd": Launch(64, None, False, True), "scalar": Launch(48, None, False, False),
              "workgroup": Launch(256, 64, True, False)}[path]
    texels = np.random.default_rng(9).random((layout.texel_count, 3)).astype(np.float32)
    ref = project_f64(texels, layout, 3)
    for method in ("onthefly", "table"):
        got = Projector(rt, layout, 3, method, launch).project(texels)
        assert np.all(np.abs(got - ref) <= 1e-5 * _condition(texels, layout, 3))
