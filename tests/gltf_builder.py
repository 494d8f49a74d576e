"""Write small glTF 2.0 files by hand for the tests: JSON plus a base64 buffer."""

import base64
import json
import struct

import numpy as np


class GltfBuilder:
    def __init__(self):
        self.tree = {"asset": {"version": "2.0"}, "scenes": [{"nodes": []}], "scene": 0,
                     "nodes": [], "meshes": [], "accessors": [], "bufferViews": [],
                     "buffers": [], "materials": []}
        self.blob = bytearray()

    def accessor(self, array, kind: str, target=None) -> int:
        array = np.ascontiguousarray(array)
        ctype = {np.dtype("float32"): 5126, np.dtype("uint32"): 5125}[array.dtype]
        offset = len(self.blob)
        self.blob += array.tobytes()
        self.blob += b"\0" * (-len(self.blob) % 4)
        view = {"buffer": 0, "byteOffset": offset, "byteLength": array.nbytes}
        if target:
            view["target"] = target
        self.tree["bufferViews"].append(view)
        acc = {"bufferView": len(self.tree["bufferViews"]) - 1, "componentType": ctype,
               "count": int(array.shape[0]), "type": kind}
        if kind == "VEC3" and ctype == 5126:
            acc["min"] = array.min(axis=0).tolist()
            acc["max"] = array.max(axis=0).tolist()
        self.tree["accessors"].append(acc)
        return len(self.tree["accessors"]) - 1

    def primitive(self, positions, faces, normals=None, uv0=None, uv1=None, material=None,
                  mode=None) -> dict:
        attrs = {"POSITION": self.accessor(np.asarray(positions, np.float32), "VEC3", 34962)}
        if normals is not None:
            attrs["NORMAL"] = self.accessor(np.asarray(normals, np.float32), "VEC3", 34962)
        if uv0 is not None:
            attrs["TEXCOORD_0"] = self.accessor(np.asarray(uv0, np.float32), "VEC2", 34962)
        if uv1 is not None:
            attrs["TEXCOORD_1"] = self.accessor(np.asarray(uv1, np.float32), "VEC2", 34962)
        prim = {"attributes": attrs}
        if faces is not None:
            prim["indices"] = self.accessor(np.asarray(faces, np.uint32).ravel(), "SCALAR",
                                            34963)
        if material is not None:
            prim["material"] = material
        if mode is not None:
            prim["mode"] = mode
        return prim

    def mesh(self, primitives, name="mesh") -> int:
        self.tree["meshes"].append({"name": name, "primitives": primitives})
        return len(self.tree["meshes"]) - 1

    def node(self, root=True, **fields) -> int:
        self.tree["nodes"].append(fields)
        index = len(self.tree["nodes"]) - 1
        if root:
            self.tree["scenes"][0]["nodes"].append(index)
        return index

    def material(self, **fields) -> int:
        """A material; diffuse (metallicFactor 0, as exporters write a non-metal) unless the
        fields say otherwise: glTF's default metallicFactor is 1, a metal."""
        pbr = fields.setdefault("pbrMetallicRoughness", {})
        pbr.setdefault("metallicFactor", 0.0)
        self.tree["materials"].append(fields)
        return len(self.tree["materials"]) - 1

    def gltf(self) -> str:
        tree = dict(self.tree)
        tree["buffers"] = [{"byteLength": len(self.blob), "uri":
                            "data:application/octet-stream;base64,"
                            + base64.b64encode(bytes(self.blob)).decode()}]
        return json.dumps(tree)

    def glb(self) -> bytes:
        tree = dict(self.tree)
        tree["buffers"] = [{"byteLength": len(self.blob)}]
        text = json.dumps(tree).encode()
        text += b" " * (-len(text) % 4)
        blob = bytes(self.blob) + b"\0" * (-len(self.blob) % 4)
        body = (struct.pack("<II", len(text), 0x4E4F534A) + text
                + struct.pack("<II", len(blob), 0x004E4942) + blob)
        return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def quad(size=1.0):
    """A unit square in the XZ plane facing +Y, with UVs."""
    s = size / 2
    pos = [[-s, 0, -s], [s, 0, -s], [s, 0, s], [-s, 0, s]]
    faces = [[0, 2, 1], [0, 3, 2]]
    normals = [[0, 1, 0]] * 4
    uv = [[0, 0], [1, 0], [1, 1], [0, 1]]
    return pos, faces, normals, uv
