"""Scene files (TOML) for what glTF cannot say, and `load_scene`, the one way scenes come in.

    scene = "apartment.glb"            # a .gltf/.glb/.obj/.ply (relative to this file) or builtin:NAME
    [environment]                      # one of: map, constant, zenith/horizon/ground
    map = "sky.hdr"                    # .exr/.hdr in any layout gi-bake sh reads
    intensity = 1.0
    [sun]                              # a directional light, in lux
    direction = [0.3, -0.8, 0.5]       # the way the light travels (or elevation/azimuth in degrees)
    irradiance = 80000
    color = [1.0, 0.95, 0.9]
    [probes]
    positions = [[1.0, 1.2, 0.5]]
    [dynamic]
    meshes = ["vase"]                  # node/mesh names lit by SH probes instead of lightmaps
    [bake]                             # defaults for the bake; CLI flags override them
    texel_density = 20                 # texels per metre
    directions = 256
    bounces = 3                        # or "auto"
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.scene.builtin import is_builtin, load_builtin
from gi.scene.io import load_scene_file
from gi.scene.model import Environment, Light, Scene

BAKE_KEYS = {
    "texel_density": float, "resolution": int, "directions": int, "bounces": (int, str),
    "seed": int, "lmax": int, "padding": int, "atlas": str,
}
_SECTIONS = {"scene", "environment", "sun", "probes", "dynamic", "bake"}


def load_scene(spec: str | Path) -> Scene:
    """A scene from `builtin:NAME[?k=v...]`, a .toml scene file or a mesh file."""
    text = str(spec)
    if is_builtin(text):
        return load_builtin(text)
    path = Path(text)
    if path.suffix.lower() == ".toml":
        return load_toml(path)
    return load_scene_file(path)


def _vec3(value, what: str, path: Path) -> np.ndarray:
    try:
        v = np.asarray(value, float).reshape(3)
    except (ValueError, TypeError):
        raise GiError(f"{path}: {what} must be three numbers") from None
    if not np.all(np.isfinite(v)):
        raise GiError(f"{path}: {what} must be finite")
    return v


def _number(value, what: str, path: Path, lo: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise GiError(f"{path}: {what} must be a number")
    if value < lo:
        raise GiError(f"{path}: {what} must be at least {lo}")
    return float(value)


def load_toml(path: Path) -> Scene:
    if not path.is_file():
        raise GiError(f"{path}: no such file")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise GiError(f"{path}: not valid TOML ({err})") from None
    unknown = set(doc) - _SECTIONS
    if unknown:
        raise GiError(f"{path}: unknown key {sorted(unknown)[0]!r} (known: "
                      f"{', '.join(sorted(_SECTIONS))})")
    if "scene" not in doc or not isinstance(doc["scene"], str):
        raise GiError(f"{path}: say which scene to load: scene = \"file.glb\" or \"builtin:NAME\"")
    target = doc["scene"]
    scene = load_scene(target if is_builtin(target) else path.parent / target)

    env = doc.get("environment")
    if env is not None:
        scene.environment = _environment(env, path)
    sun = doc.get("sun")
    if sun is not None:
        scene.lights.append(_sun(sun, path))
    probes = doc.get("probes", {}).get("positions")
    if probes is not None:
        try:
            p = np.asarray(probes, float).reshape(-1, 3)
        except (ValueError, TypeError):
            raise GiError(f"{path}: probes.positions must be a list of [x, y, z]") from None
        scene.probes = p
    names = doc.get("dynamic", {}).get("meshes", [])
    known = {m.name for m in scene.meshes}
    for name in names:
        if name not in known:
            raise GiError(f"{path}: dynamic mesh {name!r} is not in the scene (it has "
                          f"{', '.join(sorted(known)[:8])}{'...' if len(known) > 8 else ''})")
    for m in scene.meshes:
        if m.name in names:
            m.dynamic = True
    scene.settings.update(_bake_settings(doc.get("bake", {}), path))
    return scene


def _environment(env: dict, path: Path) -> Environment:
    intensity = _number(env.get("intensity", 1.0), "environment.intensity", path)
    if "map" in env:
        map_path = path.parent / str(env["map"])
        if not map_path.is_file():
            raise GiError(f"{path}: environment map {map_path} does not exist")
        return Environment("map", map_path=str(map_path), intensity=intensity)
    if "constant" in env:
        return Environment("constant", color=_vec3(env["constant"], "environment.constant", path),
                           intensity=intensity)
    if "zenith" in env:
        zen = _vec3(env["zenith"], "environment.zenith", path)
        hor = _vec3(env.get("horizon", env["zenith"]), "environment.horizon", path)
        gnd = _vec3(env.get("ground", [0, 0, 0]), "environment.ground", path)
        return Environment("gradient", zenith=zen * intensity, horizon=hor * intensity,
                           ground=gnd * intensity)
    raise GiError(f"{path}: [environment] needs map, constant or zenith (and horizon, ground)")


def _sun(sun: dict, path: Path) -> Light:
    if "direction" in sun:
        d = _vec3(sun["direction"], "sun.direction", path)
    elif "elevation" in sun:
        el = np.radians(_number(sun["elevation"], "sun.elevation", path, lo=-90))
        az = np.radians(float(sun.get("azimuth", 0.0)))
        d = -np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
    else:
        raise GiError(f"{path}: [sun] needs direction = [x, y, z] or elevation (degrees)")
    if np.linalg.norm(d) == 0:
        raise GiError(f"{path}: sun.direction must not be zero")
    return Light("directional", _vec3(sun.get("color", [1, 1, 1]), "sun.color", path),
                 _number(sun.get("irradiance", 1.0), "sun.irradiance", path), np.zeros(3),
                 d / np.linalg.norm(d), "sun")


def _bake_settings(bake: dict, path: Path) -> dict:
    out = {}
    for key, value in bake.items():
        if key not in BAKE_KEYS:
            raise GiError(f"{path}: unknown bake setting {key!r} (known: "
                          f"{', '.join(sorted(BAKE_KEYS))})")
        kind = BAKE_KEYS[key]
        if key == "bounces" and value != "auto" and not isinstance(value, int):
            raise GiError(f"{path}: bake.bounces must be a whole number or \"auto\"")
        if key != "bounces" and (isinstance(value, bool) or not isinstance(value, kind)):
            if not (kind is float and isinstance(value, int)):
                raise GiError(f"{path}: bake.{key} must be a {kind.__name__}")
        out[key] = value
    return out
