"""What a scene file adds to and changes in a scene: [[meshes]] (more scene files, moved,
turned and scaled) and [[materials]] (a material's albedo, emission, texture, sidedness, by
name); and the checks of a scene file's numbers that gi.scene.file shares."""

from __future__ import annotations

import difflib
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.core.fileio import referenced_path
from gi.scene.io import load_scene_file
from gi.scene.model import Scene, normalize_rows
from gi.scene.texture import srgb_to_linear


def suggest(word: str, known) -> str:
    close = difflib.get_close_matches(word, sorted(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def number(value, what: str, path: Path, lo: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise GiError(f"{path}: {what} must be a number")
    if value < lo:
        raise GiError(f"{path}: {what} must be at least {lo}")
    return float(value)


def vec3(value, what: str, path: Path) -> np.ndarray:
    try:
        v = np.asarray(value, float).reshape(3)
    except (ValueError, TypeError):
        raise GiError(f"{path}: {what} must be three numbers") from None
    if not np.all(np.isfinite(v)):
        raise GiError(f"{path}: {what} must be finite")
    return v


def set_material(scene: Scene, spec: dict, n: int, path: Path,
                  allow_outside: bool) -> str | None:
    """A [[materials]] table applied to the scene's material of that name; the texture's
    absolute path if it gave one."""
    what = f"materials[{n}]"
    names = [m.name for m in scene.materials]
    name = spec.get("name")
    if name not in names:
        raise GiError(f"{path}: {what}.name {name!r} is not a material of the scene"
                      f"{suggest(str(name), names)} (it has {', '.join(names[:8])}"
                      f"{'...' if len(names) > 8 else ''})")
    for mat in (m for m in scene.materials if m.name == name):
        if "albedo" in spec:
            mat.albedo = vec3(spec["albedo"], f"{what}.albedo", path)
        if "emission" in spec:
            mat.emission = vec3(spec["emission"], f"{what}.emission", path)
        if "double_sided" in spec:
            if not isinstance(spec["double_sided"], bool):
                raise GiError(f"{path}: {what}.double_sided must be true or false")
            mat.double_sided = spec["double_sided"]
    if "albedo_texture" not in spec:
        return None
    ref = referenced_path(path.parent, str(spec["albedo_texture"]), "albedo_texture",
                          allow_outside)
    try:
        from PIL import Image

        with Image.open(ref) as image:
            texture = srgb_to_linear(image)
    except (OSError, ValueError) as err:
        raise GiError(f"{path}: {what}.albedo_texture {ref}: not an image gi reads ({err})"
                      ) from None
    for mat in (m for m in scene.materials if m.name == name):
        mat.albedo_texture = texture
    return str(ref.resolve())


def add_meshes(scene: Scene, spec: dict, n: int, path: Path, allow_outside: bool) -> str:
    """The meshes (and lights) of a [[meshes]] file, transformed, added to the scene; the
    file's absolute path. The scene is no longer one glTF: its export is gi's own."""
    from scipy.spatial.transform import Rotation

    what = f"meshes[{n}]"
    if not isinstance(spec.get("file"), str):
        raise GiError(f"{path}: {what} needs file = \"mesh.glb\"")
    ref = referenced_path(path.parent, spec["file"], f"{what}.file", allow_outside)
    part = load_scene_file(ref, allow_outside)
    scale = spec.get("scale", 1.0)
    scale = (np.full(3, number(scale, f"{what}.scale", path)) if not isinstance(scale, list)
             else vec3(scale, f"{what}.scale", path))
    if np.any(scale == 0):
        raise GiError(f"{path}: {what}.scale must not be zero")
    rotation = Rotation.from_euler("xyz", vec3(spec.get("rotation", [0, 0, 0]),
                                                f"{what}.rotation", path), degrees=True)
    linear = rotation.as_matrix() @ np.diag(scale)
    move = vec3(spec.get("translation", [0, 0, 0]), f"{what}.translation", path)
    dynamic = spec.get("dynamic", False)
    if not isinstance(dynamic, bool):
        raise GiError(f"{path}: {what}.dynamic must be true or false")
    first = len(scene.materials)
    scene.materials += part.materials
    for m in part.meshes:
        m.positions = m.positions @ linear.T + move
        m.normals = normalize_rows(m.normals @ np.linalg.inv(linear))
        if np.linalg.det(linear) < 0:
            m.faces = m.faces[:, ::-1]
        m.material += first
        m.node, m.dynamic = None, dynamic or m.dynamic
        scene.meshes.append(m)
    for light in part.lights:
        light.position = linear @ light.position + move
        light.direction = normalize_rows((linear @ light.direction)[None])[0]
        light.node = None
        scene.lights.append(light)
    scene.warnings += part.warnings
    scene.source = None
    return str(ref.resolve())
