"""Scene files in, one reader a format: glTF 2.0 (.gltf/.glb, gi.scene.gltf), OBJ + MTL
(gi.scene.obj), both gi's own, and PLY through trimesh (no materials, no indices to misread).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.scene.gltf import read_gltf
from gi.scene.model import Material, Mesh, Scene, clean_mesh
from gi.scene.obj import read_obj

SUFFIXES = (".gltf", ".glb", ".obj", ".ply")


def load_scene_file(path: str | Path, allow_outside: bool = False) -> Scene:
    """Read a scene file; one-line GiError for anything that cannot be read. `allow_outside`:
    follow references out of the file's folder (gi.core.fileio.referenced_path)."""
    path = Path(path)
    if not path.is_file():
        raise GiError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise GiError(f"{path}: unsupported scene type {suffix!r}: use {', '.join(SUFFIXES)}")
    try:
        if suffix in (".gltf", ".glb"):
            scene = read_gltf(path, allow_outside)
        elif suffix == ".obj":
            scene = read_obj(path, allow_outside)
        else:
            scene = _load_ply(path)
    except GiError as err:
        raise GiError(f"{path}: {err}") from None
    except Exception as err:  # noqa: BLE001 - trimesh's PLY reader raises many kinds
        # a KeyError's text is the bare key ('y'): say what it means, a property not there
        text = [f"it has no {err.args[0]!r} property"] if isinstance(err, KeyError) and \
            err.args else str(err).strip().splitlines()
        raise GiError(f"{path}: cannot read {suffix[1:]}: "
                      f"{text[0] if text else 'the file is malformed'}") from None
    if not scene.meshes:
        raise GiError(f"{path}: the scene has no triangles to bake")
    return scene


# --- PLY ----------------------------------------------------------------------------------


def _load_ply(path: Path) -> Scene:
    import trimesh

    tm = trimesh.load(str(path), force="mesh", process=False)
    warnings = ["PLY carries no materials: albedo 0.8 grey"]
    v = np.asarray(tm.vertices, float)
    mesh = Mesh(path.stem, v, np.asarray(tm.faces, np.int64),
                np.asarray(tm.vertex_normals, float) if len(v) else np.zeros((0, 3)), 0)
    mesh = clean_mesh(mesh, warnings)
    return Scene(path.stem, [mesh] if mesh else [], [Material("default", np.full(3, 0.8),
                                                              np.zeros(3))], warnings=warnings)
