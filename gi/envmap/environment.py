"""A scene's environment (gi.scene.model.Environment) as the kernels and the host read it:
kernels/environment.cl's parameters, and its radiance on any map layout's texels, and its irradiance through SH where nothing occludes it
(the planner's "sh" rule)."""

from __future__ import annotations

import numpy as np

from gi.core.errors import GiError
from gi.core.limits import MAX_RADIANCE
from gi.envmap.layout import Layout, direction_to_texel, directions, equirect_directions
from gi.envmap.load import load_envmap
from gi.scene.model import Environment
from gi.sh.irradiance import irradiance_f64
from gi.sh.project import project_f64
from gi.sh.window import fibonacci_sphere

ENV_MAP_HEIGHT = 256  # the equirect map the kernels sample a loaded environment through
SH_TOLERANCE = 1e-3  # an unoccluded environment's SH irradiance error, relative to its mean


def environment_params(env: Environment) -> tuple[np.ndarray, np.ndarray]:
    """(16 floats for kernels/environment.cl, the equirect map or one dummy texel)."""
    p = np.zeros(16, np.float32)
    kind = {"none": 0, "constant": 1, "gradient": 2, "map": 3}[env.kind]
    p[0], p[3] = kind, env.intensity
    p[4:7], p[7:10], p[10:13], p[13:16] = env.color, env.zenith, env.horizon, env.ground
    image = np.zeros((1, 3), np.float32)
    if kind == 3:
        src = load_envmap(env.map_path)
        peak = float(src.texels.max(initial=0.0)) * env.intensity
        if not peak <= MAX_RADIANCE:
            raise GiError(f"environment map {env.map_path} x intensity {env.intensity:g}: its "
                          f"brightest texel is {peak:.3g}, beyond the {MAX_RADIANCE:g} gi "
                          "accepts (float32 sums would overflow)")
        height = min(ENV_MAP_HEIGHT, max(src.layout.n, 8))
        d = equirect_directions(height)
        image = src.texels[direction_to_texel(src.layout, d)].reshape(-1, 3)
        p[1], p[2] = 2 * height, height
    return p, np.ascontiguousarray(image, np.float32)


def environment_texels(env: Environment, layout: Layout) -> np.ndarray:
    """(T, 3) radiance of a scene environment on a layout's texels (host side)."""
    return environment_radiance(env, directions(layout))


def environment_radiance(env: Environment, d: np.ndarray) -> np.ndarray:
    """(n, 3) radiance of a scene environment towards unit directions d (n, 3), in float64:
    what kernels/environment.cl's environment_radiance returns, map lookups aside."""
    if env.kind == "constant":
        return np.tile(np.asarray(env.color, float) * env.intensity, (len(d), 1))
    if env.kind == "gradient":
        up = np.clip(d[:, 1], 0.0, 1.0)[:, None]
        return np.where(d[:, 1:2] > 0, env.horizon * (1 - up) + env.zenith * up, env.ground)
    if env.kind == "map":
        src = load_envmap(env.map_path)
        return src.texels[direction_to_texel(src.layout, d)].astype(float) * env.intensity
    return np.zeros((len(d), 3))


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
