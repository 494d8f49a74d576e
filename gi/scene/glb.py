"""The GLB container (glTF 2.0 spec §4.4): a JSON chunk and one binary chunk, and a small
writer that appends buffer views and accessors to that binary chunk. The one owner of the
format: the glTF reader (gi.scene.gltf), the exporter (gi.scene.gltf_export) and the viewer use it.
"""

from __future__ import annotations

import json
import struct

import numpy as np

from gi.core.errors import GiError

MAGIC, JSON_CHUNK, BIN_CHUNK = 0x46546C67, 0x4E4F534A, 0x004E4942
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963  # bufferView targets
FLOAT, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5123, 5125  # accessor component types
LINEAR, CLAMP_TO_EDGE = 9729, 33071  # sampler filter and wrap


def split_glb(data: bytes) -> tuple[dict, bytes | None]:
    """(JSON tree, binary chunk or None) of a .glb; GiError if it is not one."""
    if len(data) < 20:
        raise GiError("the GLB is truncated")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic == MAGIC and version == 1:
        raise GiError("a glTF 1.0 binary: not supported (gi reads glTF 2.0; convert it, e.g. "
                      "with Blender)")
    if magic != MAGIC or version != 2:
        raise GiError("not a glTF 2.0 binary (bad GLB header)")
    if length > len(data):
        raise GiError(f"the GLB is truncated ({len(data)} of {length} bytes)")
    offset, tree, binary = 12, None, None
    while offset + 8 <= length:
        size, kind = struct.unpack_from("<II", data, offset)
        chunk = data[offset + 8: offset + 8 + size]
        if len(chunk) != size:
            raise GiError("the GLB is truncated inside a chunk")
        if kind == JSON_CHUNK:
            tree = json.loads(chunk.decode("utf-8"))
        elif kind == BIN_CHUNK and binary is None:
            binary = chunk
        offset += 8 + size
    if tree is None:
        raise GiError("the GLB has no JSON chunk")
    return tree, binary


def join_glb(tree: dict, binary: bytes | None) -> bytes:
    """A .glb of a JSON tree and its binary chunk (both padded to 4 bytes as §4.4 asks)."""
    text = json.dumps(tree, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), JSON_CHUNK) + text
    if binary is not None:
        binary = binary + b"\0" * (-len(binary) % 4)
        chunks += struct.pack("<II", len(binary), BIN_CHUNK) + binary
    return struct.pack("<III", MAGIC, 2, 12 + len(chunks)) + chunks


class GlbWriter:
    """A glTF tree being built, with its one binary buffer."""

    def __init__(self, tree: dict):
        self.tree = tree
        self.blob = bytearray()

    def _list(self, key: str) -> list:
        return self.tree.setdefault(key, [])

    def view(self, data: bytes, target: int | None = None) -> int:
        offset = len(self.blob)
        self.blob += data
        self.blob += b"\0" * (-len(self.blob) % 4)  # every view starts 4-byte aligned
        v = {"buffer": 0, "byteOffset": offset, "byteLength": len(data)}
        if target:
            v["target"] = target
        self._list("bufferViews").append(v)
        return len(self.tree["bufferViews"]) - 1

    def accessor(self, array: np.ndarray, kind: str) -> int:
        """A float32 vertex attribute (kind VEC2/3/4); POSITION's min/max as §3.6.2.4 asks."""
        array = np.ascontiguousarray(array, np.float32)
        acc = {"bufferView": self.view(array.tobytes(), ARRAY_BUFFER), "componentType": FLOAT,
               "count": int(array.shape[0]), "type": kind,
               "min": array.min(axis=0).tolist(), "max": array.max(axis=0).tolist()}
        self._list("accessors").append(acc)
        return len(self.tree["accessors"]) - 1

    def indices(self, index: np.ndarray, vertex_count: int) -> int:
        small = vertex_count <= 0xFFFF
        data = np.ascontiguousarray(index, np.uint16 if small else np.uint32)
        self._list("accessors").append({
            "bufferView": self.view(data.tobytes(), ELEMENT_ARRAY_BUFFER),
            "componentType": UNSIGNED_SHORT if small else UNSIGNED_INT,
            "count": int(data.size), "type": "SCALAR"})
        return len(self.tree["accessors"]) - 1

    def image(self, data: bytes, mime: str, name: str | None = None) -> int:
        image = {"bufferView": self.view(data), "mimeType": mime}
        if name:
            image["name"] = name
        self._list("images").append(image)
        return len(self.tree["images"]) - 1

    def texture(self, image: int, sampler: int | None = None, name: str | None = None) -> int:
        tex = {"source": image}
        if sampler is not None:
            tex["sampler"] = sampler
        if name:
            tex["name"] = name
        self._list("textures").append(tex)
        return len(self.tree["textures"]) - 1

    def linear_clamp_sampler(self) -> int:
        self._list("samplers").append({"magFilter": LINEAR, "minFilter": LINEAR,
                                       "wrapS": CLAMP_TO_EDGE, "wrapT": CLAMP_TO_EDGE})
        return len(self.tree["samplers"]) - 1

    def bytes(self) -> bytes:
        tree = dict(self.tree)
        if self.blob:
            tree["buffers"] = [{"byteLength": len(self.blob)}]
        tree = {k: v for k, v in tree.items() if v not in ([], {})}
        return join_glb(tree, bytes(self.blob) if self.blob else None)
