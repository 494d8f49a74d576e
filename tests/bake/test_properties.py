"""Property tests (hypothesis): rotation invariance, energy bounds, band-limited round trips."""

from math import pi

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gi.core.color import LUMINANCE
from gi.core.runtime import get_runtime
from gi.envmap.layout import Layout, directions
from gi.sh.basis import basis_f64
from gi.sh.irradiance import irradiance_f64
from gi.sh.project import project
from gi.sh.window import fibonacci_sphere

RUN = settings(max_examples=25, deadline=None, derandomize=True,
               suppress_health_check=[HealthCheck.function_scoped_fixture])


def rotation(a, b, c) -> np.ndarray:
    """Rotation matrix from Euler angles (z, y, z)."""
    def rz(t):
        return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])

    def ry(t):
        return np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])

    return rz(a) @ ry(b) @ rz(c)


def _lobe_env(layout, axis, sharpness, floor):
    """A smooth radiance lobe around `axis` plus a constant: L(w) = floor + exp(k (w.a - 1))."""
    d = directions(layout)
    return (floor + np.exp(sharpness * (d @ axis - 1.0)))[:, None] * np.ones(3)


angles = st.floats(0, 2 * pi, allow_nan=False)


@RUN
@given(a=angles, b=st.floats(0, pi), c=angles, k=st.floats(0.5, 4.0), floor=st.floats(0, 1))
def test_irradiance_is_rotation_invariant(a, b, c, k, floor):
    # E of the environment rotated by R at R n equals E of the original at n. The lobe is
    # smooth and band-limited enough that lmax 4 truncation and N = 64 quadrature errors are
    # below 1% of E's mean; the property must hold to that level whatever R is.
    rt = get_runtime()
    layout = Layout("cube", 48)
    axis = np.array([0.3, 0.5, 0.81])
    axis /= np.linalg.norm(axis)
    r = rotation(a, b, c)
    base = project(rt, _lobe_env(layout, axis, k, floor).astype(np.float32), layout, 4)
    turned = project(rt, _lobe_env(layout, r @ axis, k, floor).astype(np.float32), layout, 4)
    n = fibonacci_sphere(200)
    e0 = irradiance_f64(base, 4, n)
    e1 = irradiance_f64(turned, 4, n @ r.T)
    assert np.abs(e1 - e0).max() <= 0.01 * np.abs(e0).mean() + 1e-6


@RUN
@given(seed=st.integers(0, 2**31 - 1), lmax=st.integers(0, 6))
def test_band_limited_functions_round_trip(seed, lmax):
    # projecting sum_k c_k Y_k back recovers c_k to the layout's quadrature error, which at
    # N = 96 on a cube is below 1e-3 of the largest coefficient for l <= 6 (Gram matrix test)
    rt = get_runtime()
    layout = Layout("cube", 96)
    c = np.random.default_rng(seed).normal(size=((lmax + 1) ** 2, 3))
    texels = basis_f64(directions(layout), lmax) @ c
    got = project(rt, texels.astype(np.float32), layout, lmax)
    assert np.abs(got - c).max() <= 2e-3 * np.abs(c).max() + 1e-6


@settings(max_examples=8, deadline=None, derandomize=True)
@given(rho=st.floats(0.0, 0.95), le=st.floats(0.1, 10.0))
def test_energy_never_exceeds_what_the_lights_deliver(rho, le):
    # in the integrating sphere the outgoing radiance after any number of bounces is at most
    # Le / (1 - rho), the sum of the whole series, and at least Le
    from gi.bake import BakeSettings, bake
    from gi.scene.builtin import load_builtin

    rt = get_runtime()
    r = bake(rt, load_builtin(f"builtin:sphere-interior?albedo={rho}&emission={le}&subdivisions=2"),
             BakeSettings(resolution=32, directions=16, bounces=2, light_samples=8))
    lum = r.radiance @ LUMINANCE
    # area-light noise: within 6 reported standard errors of the bound
    se = rho * r.std_error / pi
    assert np.all(lum <= le / (1 - rho) + 6 * se + 1e-5 * le)
    assert np.all(lum >= le * (1 - 1e-5))
