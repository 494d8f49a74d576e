"""Deringing windows: `auto` is the mildest window that keeps E(n) >= 0, at any lmax."""

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.envmap.layout import Layout
from gi.envmap.load import sky
from gi.sh.irradiance import irradiance_f64
from gi.sh.project import project_f64
from gi.sh.window import auto_window, fibonacci_sphere, hann, lanczos, window_weights

DENSE = fibonacci_sphere(20000)  # denser than the 4096 normals auto_window checks


@pytest.fixture(scope="module")
def sun_sky():
    layout = Layout("equirect", 128)
    env = sky(layout, sun_radiance=1e6, sun_cos_radius=0.9995)
    return layout, env.texels


@pytest.mark.parametrize("lmax", [1, 2, 3, 4, 6, 8])
def test_auto_keeps_irradiance_non_negative(sun_sky, lmax):
    layout, texels = sun_sky
    c = project_f64(texels, layout, lmax)
    plain = irradiance_f64(c, lmax, DENSE)
    assert plain.min() < 0  # a sun 1e6 x the sky rings below zero unwindowed
    w, width = auto_window(c, lmax)
    e = irradiance_f64(c, lmax, DENSE, w)
    # Non-negative on the 4096 checked normals within 1e-6 of the mean; between them E is
    # smooth (band-limited), so the denser set may dip by at most a little more.
    assert e.min() >= -1e-3 * np.abs(e).mean()
    # Mildest: a 1% wider window rings again on the checked normals.
    wider = irradiance_f64(c, lmax, fibonacci_sphere(4096), hann(lmax, width * 1.01))
    assert wider.min() < -1e-6 * np.abs(wider).mean()


def test_auto_is_no_window_when_nothing_rings():
    layout = Layout("equirect", 32)
    c = project_f64(np.ones((layout.texel_count, 3)), layout, 4)
    w, width = auto_window(c, 4)
    assert np.isinf(width) and np.all(w == 1)


def test_window_shapes():
    for fn in (hann, lanczos):
        w = fn(6)
        assert w[0] == 1 and np.all(np.diff(w) < 0) and np.all(w > 0)
        assert fn(6, 3.0)[3:].max() == 0  # bands at or past the width are cut
    assert np.allclose(hann(2), [1, 0.75, 0.25])


def test_windowed_band0_is_untouched():
    # Windows never change the mean: E averaged over the sphere is pi L_00 / sqrt(4 pi).
    c = np.random.default_rng(0).random((25, 3))
    for name in ("none", "hann", "lanczos"):
        w, _ = window_weights(name, 4)
        e = irradiance_f64(c, 4, DENSE, w)
        assert np.allclose(e.mean(axis=0), np.pi * c[0] / np.sqrt(4 * np.pi), rtol=1e-3)


def test_unknown_window():
    with pytest.raises(GiError, match="window"):
        window_weights("gauss", 2)
