"""The irradiance of an environment nothing occludes, through its SH (paper §4, eq. 8): the
planner's "sh" rule, which lights such a scene without rays, and the band limit it takes."""

from __future__ import annotations

import numpy as np

from gi.envmap.environment import environment_texels
from gi.envmap.layout import Layout
from gi.scene.model import Environment
from gi.sh.irradiance import irradiance_f64
from gi.sh.project import project_f64
from gi.sh.window import fibonacci_sphere

SH_TOLERANCE = 1e-3  # an unoccluded environment's SH irradiance error, relative to its mean


def environment_lmax(env: Environment, tolerance: float = SH_TOLERANCE, height: int = 64) -> int:
    """The smallest lmax whose irradiance is within `tolerance` of the mean of lmax 8's."""
    layout = Layout("equirect", height)
    texels = environment_texels(env, layout)
    coeffs = project_f64(texels, layout, 8)
    normals = fibonacci_sphere(1024)
    full = irradiance_f64(coeffs, 8, normals)
    scale = max(float(np.abs(full).mean()), 1e-300)
    for lmax in range(9):
        k = (lmax + 1) ** 2
        if np.abs(irradiance_f64(coeffs[:k], lmax, normals) - full).max() <= tolerance * scale:
            return lmax
    return 8


def environment_irradiance(env: Environment, lmax: int, normals: np.ndarray) -> np.ndarray:
    """E(n) of an unoccluded environment through its SH at lmax (the plan's "sh" rule)."""
    # fine enough that the quadrature error (~h^2/24 of the mean) stays near 1e-5
    layout = Layout("equirect", 512 if lmax <= 4 else 256)
    coeffs = project_f64(environment_texels(env, layout), layout, lmax)
    return irradiance_f64(coeffs, lmax, normals)
