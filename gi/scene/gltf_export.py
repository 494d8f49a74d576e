"""Write baked scenes as glTF 2.0 binaries (.glb): plain JSON + one buffer, no dependencies.

Two variants (docs/bake.md):
- `baked.glb`: the scene's materials, the lightmap UVs as TEXCOORD_1 and the lightmap as its own
  texture, RGBM-encoded (rgb x a x range, linear irradiance E), named in each material's
  `extras.gi_lightmap` for viewers that apply lightmaps;
- `baked_unlit.glb`: `KHR_materials_unlit` with the outgoing radiance (Le + rho E / pi),
  tone-mapped to sRGB, as the base colour texture on TEXCOORD_0 = the lightmap UVs, which any
  glTF viewer shows as baked.
"""

from __future__ import annotations

import io
import json
import struct

import numpy as np


class _Glb:
    def __init__(self):
        self.tree = {"asset": {"version": "2.0", "generator": "gi"}, "scene": 0,
                     "scenes": [{"nodes": []}], "nodes": [], "meshes": [], "materials": [],
                     "accessors": [], "bufferViews": [], "buffers": [], "images": [],
                     "textures": [], "samplers": [{"magFilter": 9729, "minFilter": 9729,
                                                   "wrapS": 33071, "wrapT": 33071}]}
        self.blob = bytearray()

    def view(self, data: bytes, target: int | None = None) -> int:
        offset = len(self.blob)
        self.blob += data
        self.blob += b"\0" * (-len(self.blob) % 4)
        v = {"buffer": 0, "byteOffset": offset, "byteLength": len(data)}
        if target:
            v["target"] = target
        self.tree["bufferViews"].append(v)
        return len(self.tree["bufferViews"]) - 1

    def accessor(self, array: np.ndarray, kind: str) -> int:
        array = np.ascontiguousarray(array, np.float32)
        acc = {"bufferView": self.view(array.tobytes(), 34962), "componentType": 5126,
               "count": int(array.shape[0]), "type": kind}
        if kind == "VEC3":
            acc["min"], acc["max"] = array.min(axis=0).tolist(), array.max(axis=0).tolist()
        self.tree["accessors"].append(acc)
        return len(self.tree["accessors"]) - 1

    def png_texture(self, rgba8: np.ndarray) -> int:
        from PIL import Image

        out = io.BytesIO()
        Image.fromarray(rgba8).save(out, format="PNG")
        self.tree["images"].append({"bufferView": self.view(out.getvalue()),
                                    "mimeType": "image/png"})
        self.tree["textures"].append({"source": len(self.tree["images"]) - 1, "sampler": 0})
        return len(self.tree["textures"]) - 1

    def bytes(self) -> bytes:
        tree = dict(self.tree)
        tree["buffers"] = [{"byteLength": len(self.blob)}]
        tree = {k: v for k, v in tree.items() if v != []}
        text = json.dumps(tree).encode()
        text += b" " * (-len(text) % 4)
        body = (struct.pack("<II", len(text), 0x4E4F534A) + text
                + struct.pack("<II", len(self.blob), 0x004E4942) + bytes(self.blob))
        return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def rgbm_encode(linear: np.ndarray, value_range: float) -> np.ndarray:
    """uint8 RGBA with rgb * a * range = the value (a rounded up to keep rgb <= 1)."""
    x = np.maximum(np.nan_to_num(linear), 0) / value_range
    m = np.clip(np.ceil(x.max(axis=-1) * 255) / 255, 1 / 255, 1.0)
    rgb = np.clip(x / m[..., None], 0, 1)
    return np.concatenate([np.round(rgb * 255), np.round(m[..., None] * 255)],
                          axis=-1).astype(np.uint8)


def baked_glb(meshes: list[dict], lightmap: np.ndarray, radiance_srgb8: np.ndarray,
              unlit: bool) -> bytes:
    """meshes: dicts of name, positions (V,3), normals (V,3), uv1 (V,2) normalised, albedo,
    emission, double_sided; unindexed triangles (V = 3F)."""
    g = _Glb()
    if unlit:
        tex = g.png_texture(np.concatenate([radiance_srgb8, np.full(
            radiance_srgb8.shape[:2] + (1,), 255, np.uint8)], axis=-1))
        g.tree["extensionsUsed"] = ["KHR_materials_unlit"]
        g.tree["materials"].append({"name": "baked", "extensions": {"KHR_materials_unlit": {}},
                                    "pbrMetallicRoughness": {"baseColorTexture": {
                                        "index": tex, "texCoord": 0}, "metallicFactor": 0.0}})
    else:
        value_range = float(max(np.percentile(lightmap, 99.9), 1e-6) * 1.0001)
        value_range = max(value_range, float(lightmap.max()) / 255.0 * 1.0001)
        tex = g.png_texture(rgbm_encode(lightmap, value_range))
    for mesh in meshes:
        attrs = {"POSITION": g.accessor(mesh["positions"], "VEC3"),
                 "NORMAL": g.accessor(mesh["normals"], "VEC3")}
        if unlit:
            attrs["TEXCOORD_0"] = g.accessor(mesh["uv1"], "VEC2")
            material = 0
        else:
            attrs["TEXCOORD_1"] = g.accessor(mesh["uv1"], "VEC2")
            g.tree["materials"].append({
                "name": mesh["name"],
                "pbrMetallicRoughness": {"baseColorFactor": [*map(float, mesh["albedo"]), 1.0],
                                         "metallicFactor": 0.0, "roughnessFactor": 1.0},
                "emissiveFactor": [float(min(c, 1.0)) for c in mesh["emission"]],
                "doubleSided": bool(mesh["double_sided"]),
                "extras": {"gi_lightmap": {"index": tex, "texCoord": 1, "encoding": "RGBM",
                                           "range": value_range,
                                           "quantity": "irradiance E, linear RGB"}},
            })
            if max(mesh["emission"]) > 1.0:
                strength = float(max(mesh["emission"]))
                g.tree["materials"][-1]["emissiveFactor"] = [
                    float(c / strength) for c in mesh["emission"]]
                g.tree["materials"][-1]["extensions"] = {
                    "KHR_materials_emissive_strength": {"emissiveStrength": strength}}
                g.tree.setdefault("extensionsUsed", [])
                if "KHR_materials_emissive_strength" not in g.tree["extensionsUsed"]:
                    g.tree["extensionsUsed"].append("KHR_materials_emissive_strength")
            material = len(g.tree["materials"]) - 1
        g.tree["meshes"].append({"name": mesh["name"],
                                 "primitives": [{"attributes": attrs, "material": material}]})
        g.tree["nodes"].append({"name": mesh["name"], "mesh": len(g.tree["meshes"]) - 1})
        g.tree["scenes"][0]["nodes"].append(len(g.tree["nodes"]) - 1)
    return g.bytes()
