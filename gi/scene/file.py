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
    [[lights]]                         # any number: point/spot in candela, directional in lux
    type = "spot"                      # KHR_lights_punctual's fields; cones in degrees
    position = [2.0, 2.5, 1.0]
    direction = [0, -1, 0]
    intensity = 800
    outer_cone = 40
    [camera]                           # the preview's and gi-view's camera (else the glTF's)
    eye = [5.6, 1.9, 0.4]
    target = [2.0, 0.6, 3.6]
    [[materials]]                      # change a material of the scene, found by name
    name = "floor"
    albedo = [0.6, 0.5, 0.4]           # rho, linear; multiplies albedo_texture
    emission = [0, 0, 0]               # Le
    albedo_texture = "oak.png"         # 8-bit sRGB, on the mesh's TEXCOORD_0
    double_sided = false
    [[meshes]]                         # more meshes, from any scene file gi reads
    file = "chair.glb"
    translation = [1.0, 0.0, 2.0]
    rotation = [0, 90, 0]              # degrees about X, then Y, then Z
    scale = 1.0                        # or [sx, sy, sz]
    dynamic = false                    # lit by SH probes instead of the lightmap
    [bake]                             # defaults for the bake; CLI flags override them
    texel_density = 20                 # texels per metre
    directions = 256
    bounces = 3                        # or "auto"; any key of BAKE_KEYS (BakeSettings' names)

`scene` may be left out when [[meshes]] bring the geometry. Files the scene refers to (`scene`,
`environment.map`, `meshes.file`, `materials.albedo_texture`, and a scene file's own
references) must lie in its folder unless the caller allows otherwise; unknown keys are errors.
`Scene.recipe` is the file as it resolved (references absolute, no [bake]): a bake writes it
with its settings as `scene.toml` (gi.output.recipe), and baking that file makes the same bake.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.core.fileio import referenced_path
from gi.scene.builtin import is_builtin, load_builtin
from gi.scene.compose import add_meshes, number, set_material, suggest, vec3
from gi.scene.io import load_scene_file
from gi.scene.model import (MAX_ANGULAR_DIAMETER_DEG, SUN_ANGULAR_DIAMETER, Environment,
                            Light, Scene)
from gi.scene.validate import check_scene

# [bake] keys: BakeSettings / UVSettings fields (tests/core/test_layout.py holds them to it)
BAKE_KEYS = {
    "texel_density": float, "resolution": int, "padding": int, "atlas": str,
    "directions": int, "bounces": (int, str), "estimator": str, "light_samples": int,
    "lit_samples": int,
    "indirect_spacing": (int, str), "seed": int, "env_lmax": int, "shadows": str,
    "shadow_samples": int, "shadow_map_resolution": int, "shadow_bias": float, "shadow_pcf": int,
    "visibility": str, "peel_resolution": int, "peel_layers": int, "leak_guard": bool,
    "stitch": bool, "denoise": bool, "directional": str, "max_rays": int,
    "target_error": float, "time_budget": float,  # --target-error, --time-budget
}
SECTIONS = {  # every key a scene file may hold, by section
    "environment": {"map", "constant", "zenith", "horizon", "ground", "intensity"},
    "sun": {"direction", "elevation", "azimuth", "irradiance", "color", "angular_diameter"},
    "probes": {"positions"},
    "dynamic": {"meshes"},
    "camera": {"eye", "target"},
    "bake": set(BAKE_KEYS),
}
LIGHT_KEYS = {"type", "position", "direction", "color", "intensity", "inner_cone",
              "outer_cone", "range", "name",  # [[lights]]: KHR_lights_punctual's fields
              "angular_diameter"}  # and a directional light's disc, degrees
MATERIAL_KEYS = {"name", "albedo", "emission", "albedo_texture", "double_sided"}
MESH_KEYS = {"file", "translation", "rotation", "scale", "dynamic"}
ARRAYS = {"lights": LIGHT_KEYS, "materials": MATERIAL_KEYS, "meshes": MESH_KEYS}
MAX_PROBES = 10_000


def load_scene(spec: str | Path, allow_outside: bool = False,
               lighting: dict | None = None) -> Scene:
    """A scene from `builtin:NAME[?k=v...]`, a .toml scene file or a mesh file. Files a scene
    file refers to must lie in its folder unless `allow_outside`. `lighting`: an
    `environment` and/or a `sun` table, as a scene file writes them (the CLI's --sky and
    --sun; an environment map's path absolute): they replace the scene file's own, or light
    a mesh file or builtin that has none, and go into the recipe like the file's."""
    text = str(spec)
    lighting = lighting or {}
    if Path(text).suffix.lower() == ".toml" and not is_builtin(text):
        return check_scene(load_toml(Path(text), allow_outside, overrides=lighting))
    if is_builtin(text):
        scene = load_builtin(text)
        scene.recipe = {"scene": text}
    else:
        scene = load_scene_file(Path(text), allow_outside)
        scene.recipe = {"scene": str(Path(text).resolve())}
    flags = Path.cwd() / "the command line"  # what a fault in the flags' tables names
    if "environment" in lighting:
        scene.environment = _environment(lighting["environment"], flags, True)
    if "sun" in lighting:
        scene.lights.append(_sun(lighting["sun"], flags))
    scene.recipe.update(lighting)
    return check_scene(scene)


def load_toml(path: Path, allow_outside: bool = False, _including: tuple = (),
              overrides: dict | None = None) -> Scene:
    """A scene file's scene; `overrides` replace its top-level tables (load_scene's
    `lighting`), their files named as given (absolute)."""
    if not path.is_file():
        raise GiError(f"{path}: no such file")
    try:
        doc = tomllib.loads(path.read_bytes().decode("utf-8-sig"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise GiError(f"{path}: not valid TOML ({err})") from None
    overrides = overrides or {}
    doc.update(overrides)
    _check_keys(doc, path)
    if "scene" not in doc and not doc.get("meshes"):
        raise GiError(f"{path}: say which scene to load: scene = \"file.glb\" or "
                      "\"builtin:NAME\" (or give [[meshes]])")
    recipe = {k: v for k, v in doc.items() if k != "bake"}
    target = doc.get("scene")
    if target is None:
        scene = Scene(path.stem, [], [])
    elif not isinstance(target, str):
        raise GiError(f"{path}: scene must be a file name or \"builtin:NAME\"")
    elif is_builtin(target):
        scene = load_builtin(target)
    else:
        ref = referenced_path(path.parent, target, "scene", allow_outside)
        recipe["scene"] = str(ref.resolve())
        chain = (*_including, path.resolve())
        if ref.suffix.lower() == ".toml":
            if ref.resolve() in chain:
                raise GiError(f"{path}: scene files refer to each other in a loop ("
                              + " -> ".join(p.name for p in (*chain, ref)) + ")")
            scene = load_toml(ref, allow_outside, chain)
        else:
            scene = load_scene_file(ref, allow_outside)
    for n, spec in enumerate(doc.get("meshes", []), 1):
        recipe["meshes"][n - 1] = {**spec, "file": add_meshes(scene, spec, n, path,
                                                               allow_outside)}
    for n, spec in enumerate(doc.get("materials", []), 1):
        texture = set_material(scene, spec, n, path, allow_outside)
        if texture is not None:
            recipe["materials"][n - 1] = {**spec, "albedo_texture": texture}

    if "environment" in doc:
        scene.environment = _environment(doc["environment"], path,
                                         allow_outside or "environment" in overrides)
        if scene.environment.map_path:
            recipe["environment"] = {**doc["environment"], "map": scene.environment.map_path}
    if "sun" in doc:
        scene.lights.append(_sun(doc["sun"], path))
    scene.lights += [_light(spec, n, path) for n, spec in enumerate(doc.get("lights", []), 1)]
    if "camera" in doc:
        cam = doc["camera"]
        if set(cam) != {"eye", "target"}:
            raise GiError(f"{path}: [camera] needs eye = [x, y, z] and target = [x, y, z]")
        eye, target = vec3(cam["eye"], "camera.eye", path), vec3(cam["target"],
                                                                    "camera.target", path)
        if np.allclose(eye, target):
            raise GiError(f"{path}: camera.eye and camera.target must differ")
        scene.camera = (eye, target)
    if "positions" in doc.get("probes", {}):
        scene.probes = _probes(doc["probes"]["positions"], path)
    names = doc.get("dynamic", {}).get("meshes", [])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise GiError(f"{path}: dynamic.meshes must be a list of mesh names")
    known = {m.name for m in scene.meshes}
    for name in names:
        if name not in known:
            raise GiError(f"{path}: dynamic mesh {name!r} is not in the scene (it has "
                          f"{', '.join(sorted(known)[:8])}{'...' if len(known) > 8 else ''})")
    for m in scene.meshes:
        if m.name in names:
            m.dynamic = True
    scene.settings.update(_bake_settings(doc.get("bake", {}), path))
    scene.recipe = recipe
    return scene


def _check_keys(doc: dict, path: Path) -> None:
    """Unknown sections and keys are errors with the known ones named: a typo
    (`irradance = 50000`) must not quietly give a 1 lx sun."""
    for key, value in doc.items():
        if key == "scene":
            continue
        if key in ARRAYS:
            _check_array(key, value, path)
            continue
        if key not in SECTIONS:
            known = {"scene", *ARRAYS, *SECTIONS}
            raise GiError(f"{path}: unknown key {key!r}{suggest(key, known)} "
                          f"(known: {', '.join(sorted(known))})")
        if not isinstance(value, dict):
            raise GiError(f"{path}: {key} must be a table ([{key}]), not a "
                          f"{type(value).__name__}")
        for name in value:
            if name not in SECTIONS[key]:
                raise GiError(f"{path}: unknown key {key}.{name}"
                              f"{suggest(name, SECTIONS[key])} (known: "
                              f"{', '.join(sorted(SECTIONS[key]))})")


def _check_array(key: str, value, path: Path) -> None:
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise GiError(f"{path}: {key} must be tables: [[{key}]] ...")
    for n, item in enumerate(value, 1):
        for name in item:
            if name not in ARRAYS[key]:
                raise GiError(f"{path}: unknown key {key}[{n}].{name}"
                              f"{suggest(name, ARRAYS[key])} (known: "
                              f"{', '.join(sorted(ARRAYS[key]))})")


def _light(spec: dict, n: int, path: Path) -> Light:
    """A [[lights]] table as KHR_lights_punctual has it: candela for point and spot, lux
    for directional; cone angles in degrees; `direction` the way the light travels."""
    what = f"lights[{n}]"
    kind = spec.get("type")
    if kind not in ("point", "spot", "directional"):
        raise GiError(f"{path}: {what}.type must be \"point\", \"spot\" or \"directional\"")
    position = vec3(spec.get("position", [0, 0, 0]), f"{what}.position", path)
    direction = vec3(spec.get("direction", [0, -1, 0]), f"{what}.direction", path)
    if kind != "point" and np.linalg.norm(direction) == 0:
        raise GiError(f"{path}: {what}.direction must not be zero")
    if kind != "directional" and "position" not in spec:
        raise GiError(f"{path}: {what} ({kind}) needs position = [x, y, z]")
    light_range = spec.get("range")
    if "angular_diameter" in spec and kind != "directional":
        raise GiError(f"{path}: {what}.angular_diameter is for a directional light (a sun)")
    return Light(kind, vec3(spec.get("color", [1, 1, 1]), f"{what}.color", path),
                 number(spec.get("intensity", 1.0), f"{what}.intensity", path), position,
                 direction / max(np.linalg.norm(direction), 1e-300),
                 str(spec.get("name", f"light {n}")),
                 None if light_range is None else number(light_range, f"{what}.range", path),
                 np.radians(number(spec.get("inner_cone", 0.0), f"{what}.inner_cone", path)),
                 np.radians(number(spec.get("outer_cone", 45.0), f"{what}.outer_cone", path)),
                 angular_diameter=_angular_diameter(spec, what, path))


def _angular_diameter(spec: dict, what: str, path: Path) -> float:
    """A sun's `angular_diameter` in degrees (0: a hard sun), as radians."""
    if "angular_diameter" not in spec:
        return SUN_ANGULAR_DIAMETER
    deg = number(spec["angular_diameter"], f"{what}.angular_diameter", path)
    if deg > MAX_ANGULAR_DIAMETER_DEG:
        raise GiError(f"{path}: {what}.angular_diameter is {deg:g} degrees: at most "
                      f"{MAX_ANGULAR_DIAMETER_DEG:g} (the sun's is 0.53)")
    return float(np.radians(deg))


def _probes(value, path: Path) -> np.ndarray:
    try:
        p = np.asarray(value, float)
        if p.size == 0:
            return np.zeros((0, 3))
        p = p.reshape(-1, 3) if p.ndim == 2 and p.shape[1] == 3 else None
    except (ValueError, TypeError):
        p = None
    if p is None:
        raise GiError(f"{path}: probes.positions must be a list of [x, y, z]")
    if not np.all(np.isfinite(p)):
        raise GiError(f"{path}: probes.positions must be finite")
    if len(p) > MAX_PROBES:
        raise GiError(f"{path}: {len(p)} probes: at most {MAX_PROBES}")
    return p


def _environment(env: dict, path: Path, allow_outside: bool) -> Environment:
    intensity = number(env.get("intensity", 1.0), "environment.intensity", path)
    if "map" in env:
        if not isinstance(env["map"], str):
            raise GiError(f"{path}: environment.map must be a file name")
        map_path = referenced_path(path.parent, env["map"], "environment map", allow_outside)
        if not map_path.is_file():
            raise GiError(f"{path}: environment map {map_path} does not exist")
        return Environment("map", map_path=str(map_path), intensity=intensity)
    if "constant" in env:
        return Environment("constant", color=vec3(env["constant"], "environment.constant", path),
                           intensity=intensity)
    if "zenith" in env:
        zen = vec3(env["zenith"], "environment.zenith", path)
        hor = vec3(env.get("horizon", env["zenith"]), "environment.horizon", path)
        gnd = vec3(env.get("ground", [0, 0, 0]), "environment.ground", path)
        return Environment("gradient", zenith=zen * intensity, horizon=hor * intensity,
                           ground=gnd * intensity)
    raise GiError(f"{path}: [environment] needs map, constant or zenith (and horizon, ground)")


def _sun(sun: dict, path: Path) -> Light:
    if "direction" in sun:
        d = vec3(sun["direction"], "sun.direction", path)
    elif "elevation" in sun:
        el = np.radians(number(sun["elevation"], "sun.elevation", path, lo=-90))
        az = np.radians(number(sun.get("azimuth", 0.0), "sun.azimuth", path, lo=-np.inf))
        d = -np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
    else:
        raise GiError(f"{path}: [sun] needs direction = [x, y, z] or elevation (degrees)")
    if np.linalg.norm(d) == 0:
        raise GiError(f"{path}: sun.direction must not be zero")
    return Light("directional", vec3(sun.get("color", [1, 1, 1]), "sun.color", path),
                 number(sun.get("irradiance", 1.0), "sun.irradiance", path), np.zeros(3),
                 d / np.linalg.norm(d), "sun",
                 angular_diameter=_angular_diameter(sun, "sun", path))


def _bake_settings(bake: dict, path: Path) -> dict:
    out = {}
    for key, value in bake.items():
        kind = BAKE_KEYS[key]
        if key == "bounces" and value != "auto" and not isinstance(value, int):
            raise GiError(f"{path}: bake.bounces must be a whole number or \"auto\"")
        if key != "bounces" and (isinstance(value, bool) != (kind is bool)
                                 or not isinstance(value, kind)):
            if not (kind is float and isinstance(value, int) and not isinstance(value, bool)):
                raise GiError(f"{path}: bake.{key} must be a {kind.__name__}")
        if key == "atlas" and value not in ("shared", "per-object"):
            raise GiError(f"{path}: bake.atlas must be \"shared\" or \"per-object\"")
        out[key] = value
    return out
