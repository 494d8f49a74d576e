"""A scene's environment (gi.scene.model.Environment) as the kernels and the host read it:
kernels/environment.cl's parameters, and its radiance towards any direction or on any map
layout's texels (its SH irradiance where nothing occludes it: gi.sh.unoccluded)."""

from __future__ import annotations

import numpy as np

from gi.core.errors import GiError
from gi.core.limits import MAX_RADIANCE
from gi.envmap.layout import Layout, direction_to_texel, directions, equirect_directions
from gi.envmap.load import load_envmap
from gi.scene.model import Environment

ENV_MAP_HEIGHT = 256  # the equirect map the kernels sample a loaded environment through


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
