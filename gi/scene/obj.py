"""Wavefront OBJ and its MTL materials, read as the format says: gi's own reader.

trimesh's reader resolved a negative (relative) index against the file's total vertex count
instead of the count at its line, so `f -4 -3 -2 -1` after every `v` of a file landed on the
last four vertices. Here, as in Blender's and three.js's importers:

- `v x y z [r g b]` (the common vertex-colour extension), `vt u v`, `vn x y z`; `f` with
  `v`, `v/vt`, `v//vn` or `v/vt/vn` corners, 1-based, or negative: relative to the count of
  that element at that line; polygons are fanned into triangles from their first corner;
- `o` starts an object (Blender's default split); `g` names a group but does not split;
  `usemtl` switches the material: a mesh per object and material;
- `s 1`/`s off`: faces without `vn` are smooth-shaded (normals averaged over the faces that
  share a vertex) inside a smoothing group, flat outside one;
- `mtllib` names one or more MTL files (a name with spaces taken whole when it exists);
- a line ending in a backslash continues on the next; `#` starts a comment (also after a
  statement, which assimp's reader refuses);
- `l` and `p` (lines and points) are ignored with a warning.

MTL: `newmtl`, `Kd` (default 0.8 grey, Blender's), `Ke` (emitted radiance), `map_Kd` (an sRGB
colour texture, its options skipped), `d` / `Tr` / `map_d` (transparency: a BLEND cut-out,
gi.trace.cutout, alpha = d x map_d's alpha or grey). Every fault is one line naming the line
and what is wrong.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gi.core.color import srgb_decode
from gi.core.errors import GiError
from gi.core.fileio import referenced_path
from gi.scene.model import Material, Mesh, Scene, clean_mesh, normalize_rows
from gi.scene.texture import image_alpha, srgb_to_linear

DEFAULT_KD = 0.8  # a material without Kd, and faces without usemtl (Blender's default grey)
# map_* options and how many arguments each takes (-o, -s and -t take one to three numbers)
MAP_OPTIONS = {"-blendu": 1, "-blendv": 1, "-bm": 1, "-boost": 1, "-cc": 1, "-clamp": 1,
               "-imfchan": 1, "-mm": 2, "-texres": 1, "-type": 1, "-o": 3, "-s": 3, "-t": 3}


@dataclass
class ObjMaterial:
    """What gi reads of an MTL material."""

    name: str
    kd: np.ndarray
    ke: np.ndarray
    map_kd: Path | None = None
    opacity: float = 1.0  # d, or 1 - Tr
    map_d: Path | None = None


_COMMENT = re.compile(r"(?:^|(?<=\s))#")  # at a line's start or after a space: not in "a#b.png"


def logical_lines(text: str):
    """(line number, statement) of an OBJ or MTL text: comments dropped (a `#` at the start of
    a line or after whitespace), a trailing backslash joined with the next line, blank lines
    skipped; the number is the statement's first line."""
    pending, first = "", 0
    for number, raw in enumerate(text.splitlines(), 1):
        line = _COMMENT.split(raw, 1)[0].rstrip()
        if not pending:
            first = number
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        line = (pending + line).strip()
        pending = ""
        if line:
            yield first, line
    if pending.strip():
        yield first, pending.strip()


def _floats(parts: list[str], count: int, where: str) -> list[float]:
    if len(parts) < count:
        raise GiError(f"{where}: {count} numbers expected, {len(parts)} given")
    try:
        return [float(x) for x in parts]
    except ValueError:
        raise GiError(f"{where}: not a number in {' '.join(parts)!r}") from None


def _map_file(parts: list[str], folder: Path, where: str, allow_outside: bool) -> Path:
    """The file of a map_* statement, its options skipped (a name may hold spaces)."""
    i = 0
    while i < len(parts) and parts[i].lower() in MAP_OPTIONS:
        n = MAP_OPTIONS[parts[i].lower()]
        i += 1
        if n == 3:  # one to three numbers
            taken = 0
            while taken < 3 and i < len(parts) - 1 and _is_number(parts[i]):
                i, taken = i + 1, taken + 1
        else:
            i += n
    if i >= len(parts):
        raise GiError(f"{where}: no file name")
    return referenced_path(folder, " ".join(parts[i:]), "texture", allow_outside)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_mtl(path: Path, allow_outside: bool) -> dict[str, ObjMaterial]:
    """The materials of one MTL file, by name."""
    text = path.read_bytes().decode("utf-8-sig", errors="replace")
    out: dict[str, ObjMaterial] = {}
    current: ObjMaterial | None = None
    for number, line in logical_lines(text):
        key, *parts = line.split()
        key = key.lower()
        where = f"{path.name} line {number} ({key})"
        if key == "newmtl":
            name = " ".join(parts) or "default"
            current = out[name] = ObjMaterial(name, np.full(3, DEFAULT_KD), np.zeros(3))
        elif current is None:
            continue  # statements before the first newmtl belong to no material
        elif key in ("kd", "ke"):
            if parts and parts[0].lower() in ("spectral", "xyz"):
                raise GiError(f"{where}: {parts[0]} colours are not supported: give RGB")
            values = np.resize(np.asarray(_floats(parts[:3], 1, where)), 3)
            setattr(current, key, values)
        elif key == "map_kd":
            current.map_kd = _map_file(parts, path.parent, where, allow_outside)
        elif key in ("d", "tr"):
            value = _floats([p for p in parts if not p.startswith("-")][:1], 1, where)[0]
            current.opacity = value if key == "d" else 1.0 - value
        elif key == "map_d":
            current.map_d = _map_file(parts, path.parent, where, allow_outside)
    return out


def _mtllibs(folder: Path, argument: str, allow_outside: bool) -> list[Path]:
    """The files an `mtllib` statement names: the whole argument when it is a file (names with
    spaces), else each word."""
    whole = referenced_path(folder, argument, "mtllib", allow_outside)
    if whole.is_file():
        return [whole]
    return [referenced_path(folder, name, "mtllib", allow_outside) for name in argument.split()]


class _Faces:
    """The corners (v, vt, vn; -1 where absent) and smoothing of one object's faces in one
    material, as triangles."""

    def __init__(self):
        self.corners: list[tuple[int, int, int]] = []
        self.smooth: list[bool] = []


def _resolve(text: str, count: int, what: str, where: str) -> int:
    """A 0-based index from an OBJ index: 1-based, or negative counting back from `count`."""
    try:
        i = int(text)
    except ValueError:
        raise GiError(f"{where}: {what} index {text!r} is not an integer") from None
    if i == 0:
        raise GiError(f"{where}: {what} index 0 (OBJ counts from 1)")
    j = i - 1 if i > 0 else count + i
    if j < 0:
        raise GiError(f"{where}: {what} index {i} reaches before the first of the {count} "
                      f"{what}s defined so far")
    return j


def read_obj(path: Path, allow_outside: bool = False) -> Scene:
    """The scene of an OBJ file and its MTL libraries."""
    text = path.read_bytes().decode("utf-8-sig", errors="replace")
    warnings: list[str] = []
    v, vt, vn, colors = [], [], [], []
    libraries: dict[str, ObjMaterial] = {}
    groups: dict[tuple[str, str | None], _Faces] = {}
    obj_name, material, smooth = path.stem, None, False
    ignored = 0
    for number, line in logical_lines(text):
        key, *parts = line.split()
        where = f"line {number} ({key})"
        if key == "v":
            values = _floats(parts, 3, where)
            v.append(values[:3])
            colors.append(values[3:6] if len(values) >= 6 else None)
        elif key == "vt":
            uv = _floats(parts, 1, where)
            vt.append((uv + [0.0])[:2])
        elif key == "vn":
            vn.append(_floats(parts, 3, where)[:3])
        elif key == "f":
            if len(parts) < 3:
                raise GiError(f"{where}: a face needs 3 corners, {len(parts)} given")
            corners = []
            for corner in parts:
                fields = corner.split("/")
                if len(fields) > 3 or not fields[0]:
                    raise GiError(f"{where}: {corner!r} is not v, v/vt, v//vn or v/vt/vn")
                vi = _resolve(fields[0], len(v), "vertex", where)
                ti = _resolve(fields[1], len(vt), "texture coordinate", where) \
                    if len(fields) > 1 and fields[1] else -1
                ni = _resolve(fields[2], len(vn), "normal", where) \
                    if len(fields) > 2 and fields[2] else -1
                corners.append((vi, ti, ni))
            faces = groups.setdefault((obj_name, material), _Faces())
            for k in range(1, len(corners) - 1):  # a fan from the first corner
                faces.corners += [corners[0], corners[k], corners[k + 1]]
                faces.smooth.append(smooth)
        elif key == "o":
            obj_name = " ".join(parts) or path.stem
        elif key == "usemtl":
            material = " ".join(parts) or None
        elif key == "s":
            smooth = bool(parts) and parts[0].lower() not in ("off", "0")
        elif key == "mtllib" and parts:
            for lib in _mtllibs(path.parent, " ".join(parts), allow_outside):
                if lib.is_file():
                    libraries.update(read_mtl(lib, allow_outside))
                else:
                    warnings.append(f"{lib.name}: missing material library: default materials "
                                    "used")
        elif key in ("l", "p"):
            ignored += 1
    if ignored:
        warnings.append(f"{ignored} line and point elements (l, p): ignored")
    return _scene(path, groups, np.asarray(v, float).reshape(-1, 3),
                  np.asarray(vt, float).reshape(-1, 2), np.asarray(vn, float).reshape(-1, 3),
                  colors, libraries, warnings)


def _scene(path: Path, groups: dict, v: np.ndarray, vt: np.ndarray, vn: np.ndarray,
           colors: list, libraries: dict[str, ObjMaterial], warnings: list[str]) -> Scene:
    materials: list[Material] = []
    index: dict[str | None, int] = {}
    meshes: list[Mesh] = []
    has_color = any(c is not None for c in colors)
    # vertex colours are sRGB, as three.js's OBJLoader reads them
    color = srgb_decode(np.clip(np.asarray(
        [c if c is not None else (1.0, 1.0, 1.0) for c in colors], float).reshape(-1, 3),
        0.0, 1.0)) if has_color else None
    per_object = {name: sum(o == name for o, _ in groups) for name, _ in groups}
    for (obj_name, mat_name), faces in groups.items():
        corners = np.asarray(faces.corners, np.int64).reshape(-1, 3)
        for column, count, what in ((0, len(v), "vertex"), (1, len(vt), "texture coordinate"),
                                    (2, len(vn), "normal")):
            past = corners[:, column] >= count
            if past.any():
                raise GiError(f"a face names {what} {int(corners[past, column].max()) + 1} of "
                              f"{count}: the file is broken")
        if mat_name not in index:
            index[mat_name] = len(materials)
            materials.append(_material(mat_name, libraries, warnings))
        name = obj_name if per_object[obj_name] == 1 else f"{obj_name}/{mat_name or 'default'}"
        mesh = _mesh(name, index[mat_name], corners, np.asarray(faces.smooth), v, vt, vn,
                     color, warnings)
        if (mesh := clean_mesh(mesh, warnings)) is not None:
            meshes.append(mesh)
    return Scene(path.stem, meshes, materials, warnings=warnings)


def _mesh(name: str, material: int, corners: np.ndarray, smooth: np.ndarray, v: np.ndarray,
          vt: np.ndarray, vn: np.ndarray, color: np.ndarray | None,
          warnings: list[str]) -> Mesh:
    """One mesh of triangles whose corners are (v, vt, vn) rows: a vertex per distinct corner;
    a corner without vn takes its smooth normal (the area-weighted mean over the faces at its
    vertex) in a smoothing group, its face's normal outside one."""
    count = len(corners) // 3
    face = np.repeat(np.arange(count), 3)
    p = v[corners[:, 0]].reshape(count, 3, 3)
    face_n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])  # 2 x area long
    at_vertex = np.zeros_like(v)
    np.add.at(at_vertex, corners[:, 0], np.repeat(face_n, 3, axis=0))
    # how a corner's normal is found: vn's index, -1 smooth at its vertex, -2 - face: flat
    code = np.where(corners[:, 2] >= 0, corners[:, 2],
                    np.where(smooth[face], -1, -2 - face))
    key = np.stack([corners[:, 0], corners[:, 1], code], axis=1)
    unique, inverse = np.unique(key, axis=0, return_inverse=True)
    vn = vn if len(vn) else np.zeros((1, 3))  # indexed only where present
    vt = vt if len(vt) else np.zeros((1, 2))
    inverse = inverse.reshape(-1)
    normals = np.where((unique[:, 2] >= 0)[:, None], vn[np.maximum(unique[:, 2], 0)],
                       np.where((unique[:, 2] == -1)[:, None], at_vertex[unique[:, 0]],
                                face_n[np.maximum(-2 - unique[:, 2], 0)]))
    uv = None
    has_uv = unique[:, 1] >= 0
    if has_uv.any():
        if not has_uv.all():
            warnings.append(f"mesh {name!r}: {int((~has_uv).sum())} corners without texture "
                            "coordinates: (0, 0) there")
        st = vt[np.maximum(unique[:, 1], 0)] * has_uv[:, None]
        uv = np.column_stack([st[:, 0], 1.0 - st[:, 1]])  # OBJ's v points up, glTF's down
    return Mesh(name, v[unique[:, 0]], inverse.reshape(count, 3), normalize_rows(normals),
                material, uv, color0=None if color is None else color[unique[:, 0]])


def _material(name: str | None, libraries: dict[str, ObjMaterial],
              warnings: list[str]) -> Material:
    spec = libraries.get(name) if name is not None else None
    if spec is None:
        if name is not None:
            warnings.append(f"material {name!r} is in no material library: {DEFAULT_KD} grey")
        return Material(name or "default", np.full(3, DEFAULT_KD), np.zeros(3))
    if not np.any(spec.kd > 0):
        warnings.append(f"material {spec.name!r} has no diffuse part (Kd 0): gi bakes it as a "
                        "black diffuse surface")
    alpha_texture = _map(spec.map_d, alpha_map, f"material {spec.name!r}: map_d", "its d",
                         warnings)
    transparent = spec.opacity < 1.0 or alpha_texture is not None
    texture = _map(spec.map_kd, srgb_texture, f"material {spec.name!r}: texture", "its Kd",
                   warnings)
    return Material(spec.name, spec.kd, spec.ke, texture,
                    alpha_mode="BLEND" if transparent else "OPAQUE", alpha=spec.opacity,
                    alpha_texture=alpha_texture)


def _map(path: Path | None, read, what: str, instead: str,
         warnings: list[str]) -> np.ndarray | None:
    """A material's map read by `read` (None where it names none, or a missing file: said)."""
    if path is None:
        return None
    if not path.is_file():
        warnings.append(f"{what} {path.name} is missing: {instead} alone")
        return None
    return read(path)


def alpha_map(path: Path) -> np.ndarray:
    """(H, W) a map_d's alphas: its alpha channel where it has one, else its grey level."""
    from PIL import Image

    with Image.open(path) as image:
        alpha = image_alpha(image)
        return alpha if alpha is not None else np.asarray(image.convert("L"), np.float32) / 255.0


def srgb_texture(path: Path) -> np.ndarray:
    """(H, W, 3) linear float32 of an 8-bit sRGB colour texture (PNG, JPEG, ...)."""
    from PIL import Image

    with Image.open(path) as image:
        return srgb_to_linear(image)
