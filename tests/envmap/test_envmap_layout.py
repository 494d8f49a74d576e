"""Layouts: texel directions and exact solid angles, kernel (float32) against float64."""

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.envmap.layout import (Layout, cube_directions, detect_layout, direction_to_texel,
                              directions, equirect_directions, image_to_texels,
                              paraboloid_directions, solid_angles)
from gi.sh.basis import basis_f64
from gi.sh.tables import ylm_dw_table

KINDS = ["paraboloid", "cube", "equirect"]
F32 = np.finfo(np.float32).eps


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [2, 3, 7, 64, 512])
def test_solid_angles_sum_to_4pi(rt, kind, n):
    layout = Layout(kind, n)
    assert abs(solid_angles(layout).sum() / (4 * np.pi) - 1) < 1e-12
    dw = ylm_dw_table(rt, layout, 0, cache=False).dw
    assert abs(dw.astype(np.float64).sum() / (4 * np.pi) - 1) < 1e-6


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [4, 64, 512])
def test_kernel_solid_angles_match_float64(rt, kind, n):
    layout = Layout(kind, n)
    ref = solid_angles(layout)
    dw = ylm_dw_table(rt, layout, 0, cache=False).dw
    full = ref.max()
    err = np.abs(dw - ref)
    rim = np.zeros_like(ref, bool)
    if kind == "paraboloid":
        rim = (ref > 0) & (ref < 0.999 * _paraboloid_full(layout))
    # Whole texels: quadrature of ~10-150 terms, exact but for float32 rounding: 1e-6 relative.
    assert np.all(err[~rim] <= 1e-6 * ref[~rim] + 1e-9 * full)
    # Rim texels: Green's-theorem terms are O(h) while the area is O(h^2), so float32 keeps
    # ~eps/h of a full texel (h = 2/n): a bound of 4 eps / h.
    assert np.all(err[rim] <= 4 * F32 * (n / 2) * full)


def _paraboloid_full(layout):
    """Solid angle of a whole (uncut) texel at the rim, the largest a rim texel can be."""
    dw = solid_angles(layout).reshape(2, layout.n, layout.n)[0]
    return dw[dw > 0].max()


@pytest.mark.parametrize("kind", KINDS)
def test_kernel_directions_match_float64(rt, kind):
    layout = Layout(kind, 64)
    dirs = ylm_dw_table(rt, layout, 0, cache=False).dirs
    assert np.abs(dirs - directions(layout)).max() < 4 * F32
    assert np.allclose(np.linalg.norm(directions(layout), axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
def test_tables_are_orthonormal(rt, kind):
    # Sum_i Y_k Y_k' dw = delta within 1e-3 at N = 64 (the issue's bound). The table holds
    # Y_k dw; multiply by the float64 basis at the same directions.
    layout = Layout(kind, 64)
    t = ylm_dw_table(rt, layout, 4, cache=False)
    gram = t.ylm_dw.astype(np.float64) @ basis_f64(directions(layout), 4)
    assert np.abs(gram - np.eye(25)).max() < 1e-3


def test_table_is_basis_times_solid_angle(rt):
    layout = Layout("cube", 16)
    t = ylm_dw_table(rt, layout, 8, cache=False)
    ref = basis_f64(directions(layout), 8).T * solid_angles(layout)
    assert np.abs(t.ylm_dw - ref).max() < 1e-5 * solid_angles(layout).max() * 2


def test_table_cache_round_trip(rt):
    layout = Layout("paraboloid", 8)
    a = ylm_dw_table(rt, layout, 3, cache=True)
    b = ylm_dw_table(rt, layout, 3, cache=True)  # from disk
    assert np.array_equal(a.ylm_dw, b.ylm_dw) and np.array_equal(a.dw, b.dw)


def test_paraboloid_conventions():
    d = paraboloid_directions(4)
    assert np.all(d[0, ..., 2] >= 0) and np.all(d[1, ..., 2] <= 0)
    # texel (0, 0) is top-left: s < 0 (towards -x), t > 0 (towards +y), on both sides
    assert d[0, 0, 0, 0] < 0 and d[0, 0, 0, 1] > 0
    assert d[1, 0, 0, 0] < 0 and d[1, 0, 0, 1] > 0
    # rim texels outside the disk look along the rim (z = 0)
    assert abs(d[0, 0, 0, 2]) < 1e-12


def test_equirect_and_cube_conventions():
    e = equirect_directions(8)
    assert np.all(e[0, :, 1] > 0.9) and np.all(e[-1, :, 1] < -0.9)  # top row is +Y
    # the texel right of the centre column looks near +X (alpha = 0), three quarters near +Z
    assert e[4, 8, 0] > 0.9 and e[4, 12, 2] > 0.9 and e[4, 0, 0] < -0.9
    c = cube_directions(2)
    centres = c.mean(axis=(1, 2))
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    expected = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    assert np.allclose(centres, expected, atol=1e-12)
    # OpenGL orientation: +X face, texel row 0 (t = 0) is +Y (tc = -ry), column 0 is +Z
    assert c[0, 0, 0, 1] > 0 and c[0, 0, 0, 2] > 0
    # +Y face: row 0 looks towards -Z, column 0 towards -X
    assert c[2, 0, 0, 2] < 0 and c[2, 0, 0, 0] < 0


@pytest.mark.parametrize("kind", KINDS)
def test_direction_to_texel_inverts_directions(kind):
    layout = Layout(kind, 16)
    d = directions(layout)
    inside = solid_angles(layout) > 0.5 * solid_angles(layout).max() if kind == "paraboloid" \
        else np.ones(len(d), bool)
    idx = direction_to_texel(layout, d)
    assert np.array_equal(idx[inside], np.arange(len(d))[inside])


def test_layout_detection():
    assert detect_layout((64, 128, 3)) == (Layout("equirect", 64), "equirect")
    assert detect_layout((128, 64, 3)) == (Layout("paraboloid", 64), "stacked")
    assert detect_layout((64, 128, 3), "paraboloid") == (Layout("paraboloid", 64), "side")
    assert detect_layout((384, 64, 3)) == (Layout("cube", 64), "strip-v")
    assert detect_layout((64, 384, 3)) == (Layout("cube", 64), "strip-h")
    with pytest.raises(GiError, match="fits no layout"):
        detect_layout((100, 150, 3))
    with pytest.raises(GiError, match="not a cube map"):
        detect_layout((64, 128, 3), "cube")


def test_side_by_side_and_strips_reorder_to_flat_order():
    n = 4
    img = np.arange(n * 2 * n, dtype=float).reshape(n, 2 * n, 1)
    flat = image_to_texels(img, "side")[:, 0]
    assert np.array_equal(flat[: n * n], img[:, :n, 0].ravel())
    assert np.array_equal(flat[n * n:], img[:, n:, 0].ravel())
