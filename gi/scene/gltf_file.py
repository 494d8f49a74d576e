"""A glTF 2.0 file as data (https://registry.khronos.org/glTF/specs/2.0/): its buffers,
buffer views and accessors, and its node graph; gi.scene.gltf makes the scene of it.

- Accessors (§3.6.2): every component type, `normalized` integers mapped to [0, 1] / [-1, 1]
  (so `KHR_mesh_quantization`'s integer positions and normals read as the spec's floats),
  byte strides, sparse substitution, and accessors with no buffer view (zeros, then sparse).
- Buffer views compressed by `EXT_meshopt_compression` are decoded (gi.scene.meshopt); the
  fallback buffer they stand over is never read.
- The node graph is walked from the scene's roots with a stack (no recursion: a chain of
  100,000 nodes is one pass); a node reached twice (a cycle, which the spec forbids) is cut.
- glTF 1.0, and any required extension gi does not read, are refused by name.

Every fault is one line naming what is wrong: which accessor, which index, which limit.
"""

from __future__ import annotations

import base64
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from gi.core.errors import GiError
from gi.core.fileio import referenced_path
from gi.scene.meshopt import decode_view

COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
              5126: np.float32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
TRIANGLES, STRIP, FAN = 4, 5, 6  # the primitive modes that are triangles (§3.7.2.1)
READ = {"KHR_lights_punctual", "KHR_materials_emissive_strength", "KHR_mesh_quantization",
        "KHR_texture_transform", "KHR_draco_mesh_compression", "KHR_materials_unlit",
        "EXT_meshopt_compression"}


def gltf_uri_path(folder: Path, uri: str, allow_outside: bool, what: str = "uri") -> Path:
    """The file a glTF URI names (percent-decoded, relative to the glTF), by the rule of every
    file a scene names: in its folder unless allowed (gi.core.fileio.referenced_path)."""
    return referenced_path(folder, unquote(uri), what, allow_outside)


class GltfFile:
    """A glTF's JSON and the bytes its buffers hold, read on demand."""

    def __init__(self, tree: dict, binary: bytes | None, folder: Path, allow_outside: bool):
        if not isinstance(tree, dict):
            raise GiError("the glTF JSON is not an object")
        version = str(tree.get("asset", {}).get("version", "")) \
            if isinstance(tree.get("asset"), dict) else ""
        if not version.startswith("2"):
            raise GiError(f"glTF {version or '1.0'}: not supported (gi reads glTF 2.0; "
                          "convert it, e.g. with Blender)")
        unknown = sorted(set(items_of(tree, "extensionsRequired")) - READ)
        if unknown:
            raise GiError(f"uses {', '.join(map(str, unknown))}: not supported")
        self.tree, self.binary, self.folder = tree, binary, folder
        self.allow_outside = allow_outside
        self._buffers: dict[int, bytes] = {}
        self._decoded: dict[int, bytes] = {}  # meshopt views, decoded

    def item(self, kind: str, index) -> dict:
        items = items_of(self.tree, kind)
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
            raise GiError(f"{kind[:-1]} {index!r} does not exist (the file has {len(items)})")
        item = items[index]
        if not isinstance(item, dict):
            raise GiError(f"{kind[:-1]} {index} is not an object")
        return item

    def buffer(self, index: int) -> bytes:
        if index not in self._buffers:
            spec = self.item("buffers", index)
            uri = spec.get("uri")
            if uri is None:
                if self.binary is None:
                    raise GiError(f"buffer {index} has no uri and the file no GLB binary chunk")
                data = self.binary
            else:
                data = self.uri_bytes(uri, f"buffer {index}")
            if len(data) < int(spec.get("byteLength", 0)):
                raise GiError(f"buffer {index} holds {len(data)} bytes of the "
                              f"{spec.get('byteLength')} it declares")
            self._buffers[index] = data
        return self._buffers[index]

    def uri_bytes(self, uri, what: str) -> bytes:
        """The bytes a buffer's or image's uri holds: a data uri's, or its file's."""
        if not isinstance(uri, str):
            raise GiError(f"{what}: its uri is not a string")
        if uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            try:
                return base64.b64decode(payload, validate=True) if head.endswith(";base64") \
                    else unquote(payload).encode()
            except ValueError:
                raise GiError(f"{what}: a data uri that is not base64") from None
        path = gltf_uri_path(self.folder, uri, self.allow_outside, f"{what} uri")
        try:
            return path.read_bytes()
        except OSError as err:
            raise GiError(f"{what}: cannot read {path.name} ({err.strerror})") from None

    def view(self, index: int) -> tuple[bytes, int | None]:
        """(the view's bytes, its byteStride or None); an EXT_meshopt_compression view's
        decoded from its compressed bytes (once)."""
        spec = self.item("bufferViews", index)
        meshopt = spec.get("extensions", {}).get("EXT_meshopt_compression") \
            if isinstance(spec.get("extensions"), dict) else None
        if isinstance(meshopt, dict):
            if index not in self._decoded:
                where = f"bufferView {index}"
                data = decode_view(meshopt, self._range(meshopt, where), where)
                if len(data) != spec.get("byteLength"):
                    raise GiError(f"{where}: decodes to {len(data)} bytes, its byteLength "
                                  f"says {spec.get('byteLength')}")
                self._decoded[index] = data
            return self._decoded[index], spec.get("byteStride")
        return self._range(spec, f"bufferView {index}"), spec.get("byteStride")

    def _range(self, spec: dict, where: str) -> bytes:
        """The bytes a view (or a meshopt object) names in its buffer."""
        data = self.buffer(spec.get("buffer"))
        start, length = int(spec.get("byteOffset", 0)), int(spec.get("byteLength", -1))
        if start < 0 or length < 0 or start + length > len(data):
            raise GiError(f"{where} (bytes {start}..{start + length}) lies outside "
                          f"buffer {spec.get('buffer')} ({len(data)} bytes)")
        return data[start:start + length]

    def accessor(self, index: int) -> np.ndarray:
        """(count, width) float64 values of an accessor (normalized integers as the spec maps
        them, sparse substitution applied)."""
        spec = self.item("accessors", index)
        where = f"accessor {index}"
        kind, ctype = spec.get("type"), spec.get("componentType")
        if kind not in WIDTH:
            raise GiError(f"{where}: type {kind!r} is not one of {', '.join(WIDTH)}")
        if ctype not in COMPONENTS:
            raise GiError(f"{where}: componentType {ctype!r} is not a glTF component type")
        dtype, width, count = np.dtype(COMPONENTS[ctype]).newbyteorder("<"), WIDTH[kind], \
            spec.get("count")
        if not isinstance(count, int) or count < 0:
            raise GiError(f"{where}: count {count!r} is not a count")
        if "bufferView" in spec:
            data, stride = self.view(spec["bufferView"])
            values = _strided(data, int(spec.get("byteOffset", 0)), stride, dtype, width, count,
                              where)
        else:
            values = np.zeros((count, width), dtype)
        if "sparse" in spec:
            values = self._sparse(spec["sparse"], values, dtype, width, where)
        out = values.astype(np.float64)
        if spec.get("normalized") and dtype.kind in "iu":
            top = float(np.iinfo(dtype).max)
            out = np.maximum(out / top, -1.0) if dtype.kind == "i" else out / top
        return out

    def _sparse(self, sparse: dict, values: np.ndarray, dtype, width: int,
                where: str) -> np.ndarray:
        n = sparse.get("count")
        idx, val = sparse.get("indices", {}), sparse.get("values", {})
        if not isinstance(n, int) or n < 1 or idx.get("componentType") not in (5121, 5123, 5125):
            raise GiError(f"{where}: a broken sparse block")
        data, _ = self.view(idx.get("bufferView"))
        at = _strided(data, int(idx.get("byteOffset", 0)), None,
                      np.dtype(COMPONENTS[idx["componentType"]]).newbyteorder("<"), 1, n,
                      f"{where} sparse indices")[:, 0].astype(np.int64)
        if at.size and (at.max() >= len(values)):
            raise GiError(f"{where}: sparse index {int(at.max())} past its {len(values)} values")
        data, _ = self.view(val.get("bufferView"))
        new = _strided(data, int(val.get("byteOffset", 0)), None, dtype, width, n,
                       f"{where} sparse values")
        values = values.copy()
        values[at] = new
        return values


def _strided(data: bytes, offset: int, stride, dtype, width: int, count: int,
             where: str) -> np.ndarray:
    """(count, width) elements of `dtype` starting at `offset`, `stride` bytes apart."""
    size = dtype.itemsize * width
    stride = size if stride is None else int(stride)
    if stride < size:
        raise GiError(f"{where}: byteStride {stride} is smaller than an element ({size} bytes)")
    need = offset + (count - 1) * stride + size if count else 0
    if offset < 0 or need > len(data):
        raise GiError(f"{where}: {count} elements need {need} bytes of a {len(data)}-byte view")
    if count == 0:
        return np.zeros((0, width), dtype)
    rows = np.lib.stride_tricks.as_strided(
        np.frombuffer(data, np.uint8, need - offset, offset), (count, size), (stride, 1))
    return rows.copy().view(dtype).reshape(count, width)


def items_of(tree: dict, key: str) -> list:
    """tree[key] where it is a list, else none."""
    value = tree.get(key, [])
    return value if isinstance(value, list) else []


def primitive_triangles(mode: int, index: np.ndarray) -> np.ndarray:
    """(F, 3) triangles of a primitive's vertex order (§3.7.2.1)."""
    if mode == TRIANGLES:
        return index[:len(index) - len(index) % 3].reshape(-1, 3)
    if len(index) < 3:
        return np.zeros((0, 3), np.int64)
    k = np.arange(len(index) - 2)
    if mode == STRIP:  # every other triangle reversed, so that all keep the first's winding
        odd = k % 2 == 1
        return np.stack([index[k], np.where(odd, index[k + 2], index[k + 1]),
                         np.where(odd, index[k + 1], index[k + 2])], axis=1)
    return np.stack([np.full(len(k), index[0]), index[k + 1], index[k + 2]], axis=1)  # FAN


def node_matrix(node: dict) -> np.ndarray:
    """A glTF node's local transform: its `matrix` (column-major), else T * R * S."""
    if "matrix" in node:
        return np.asarray(node["matrix"], float).reshape(4, 4).T
    x, y, z, w = np.asarray(node.get("rotation", [0, 0, 0, 1]), float)
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r * np.asarray(node.get("scale", [1, 1, 1]), float), \
        node.get("translation", [0, 0, 0])
    return m


def world_matrix(nodes: list[dict], index: int) -> np.ndarray:
    """A node's world transform: the chain of local transforms up to its root (a cycle, which
    the spec forbids, is cut where it closes)."""
    parent = {c: i for i, n in enumerate(nodes) if isinstance(n, dict)
              for c in n.get("children", []) if isinstance(c, int)}
    transform, k, seen = np.eye(4), index, set()
    while k is not None and k not in seen:
        seen.add(k)
        transform = node_matrix(nodes[k]) @ transform
        k = parent.get(k)
    return transform


def world_matrices(nodes: list) -> list[np.ndarray]:
    """Every node's world transform in one pass from the roots (the nodes no node lists as a
    child); a node no root reaches (a cycle) by its own chain, cut where it closes."""
    out: list[np.ndarray | None] = [None] * len(nodes)
    for i, world in scene_nodes({"nodes": nodes}):
        out[i] = world
    return [w if w is not None else world_matrix(nodes, i) for i, w in enumerate(out)]


def scene_nodes(tree: dict) -> list[tuple[int, np.ndarray]]:
    """(node, world transform) of every node of the default scene (all roots where the file
    has no scenes), depth first with a stack, each node once."""
    nodes = items_of(tree, "nodes")
    scenes = items_of(tree, "scenes")
    if scenes:
        chosen = tree.get("scene", 0)
        scene = scenes[chosen] if isinstance(chosen, int) and 0 <= chosen < len(scenes) \
            else scenes[0]
        roots = scene.get("nodes", []) if isinstance(scene, dict) else []
    else:
        children = {c for n in nodes if isinstance(n, dict) for c in n.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    out, seen = [], set()
    stack = [(r, np.eye(4)) for r in reversed(roots)]
    while stack:
        i, above = stack.pop()
        if not isinstance(i, int) or not 0 <= i < len(nodes) or i in seen:
            continue  # a missing node or a second path to one: the graph is not a forest
        seen.add(i)
        node = nodes[i] if isinstance(nodes[i], dict) else {}
        try:
            world = above @ node_matrix(node)
        except (ValueError, TypeError):
            raise GiError(f"node {i}: a transform that is not numbers of the right count") \
                from None
        out.append((i, world))
        stack += [(c, world) for c in reversed(node.get("children", []))]
    return out
