#!/usr/bin/env python
"""Write the real-file corpus of tests/data/corpus (CC0, made by the gi project).

Each file is small and says one thing a user's file may say, written the way an exporter
writes it: by hand to the glTF 2.0 spec (tests/gltf_builder.py, as Khronos's asset generator
does: every triangle primitive mode, sparse and quantized accessors, Draco, texture
transforms, metals, cut-outs, vertex colours, normal maps without tangents), by trimesh's exporters (GLB, OBJ, PLY: another
tool's writer), and broken on purpose. `manifest.json` says what gi must do with each: read it
(how many triangles it holds, and which file assimp, the independent reader, reads for it:
assimp takes no Draco, reads KHR_mesh_quantization's positions as NaN and refuses a mesh of
mixed points, lines and triangles) and bake it into a valid glb, or refuse it in one line
naming the fault. The test is tests/scene/test_corpus.py. Run from the repository root to
write them again:

    .venv/bin/python tests/data/corpus/make_corpus.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))  # tests/, for gltf_builder

from gltf_builder import GltfBuilder  # noqa: E402

SUN = "[sun]\nelevation = 55\nazimuth = 30\nirradiance = 100\n"


def lit(g: GltfBuilder) -> None:
    """A sun (KHR_lights_punctual) 45 degrees down: the files bring their own light."""
    g.tree.setdefault("extensionsUsed", []).append("KHR_lights_punctual")
    g.tree.setdefault("extensions", {})["KHR_lights_punctual"] = {
        "lights": [{"type": "directional", "intensity": 100.0}]}
    half = np.radians(-45) / 2  # -Z (the light's way) turned 45 degrees about X, down
    g.node(name="sun", rotation=[float(np.sin(half)), 0, 0, float(np.cos(half))],
           extensions={"KHR_lights_punctual": {"light": 0}})


def floor_and_box(g: GltfBuilder, material: int | None = None) -> None:
    """A 4 m floor and a 1 m box on it (12 + 2 triangles): the scene most files light."""
    s = 2.0
    floor = g.primitive([[-s, 0, -s], [s, 0, -s], [s, 0, s], [-s, 0, s]],
                        [[0, 2, 1], [0, 3, 2]], [[0, 1, 0]] * 4,
                        [[0, 0], [1, 0], [1, 1], [0, 1]], material=material)
    g.node(name="floor", mesh=g.mesh([floor], "floor"))
    pos, faces, normals = box(1.0)
    g.node(name="box", translation=[0, 0.5, 0],
           mesh=g.mesh([g.primitive(pos, faces, normals, material=material)], "box"))


def box(size: float):
    """A closed box of 24 vertices (a normal a face) and 12 outward triangles."""
    h = size / 2
    pos, nrm, faces = [], [], []
    for axis in range(3):
        for side in (-1.0, 1.0):
            u, v = [a for a in range(3) if a != axis]
            base = len(pos)
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[v] = side * h, du * h, dv * h
                pos.append(p)
                n = np.zeros(3)
                n[axis] = side
                nrm.append(n)
            quad = [[0, 1, 2], [0, 2, 3]]
            if (side > 0) != (axis == 1):  # outward winding: (u x v) along +axis for axis 0, 2
                quad = [[0, 2, 1], [0, 3, 2]]
            faces += [[base + a for a in t] for t in quad]
    pos, nrm = np.array(pos), np.array(nrm)
    faces = np.array(faces)
    # make every face wind outward whatever the table above says
    tri = pos[faces]
    outward = np.einsum("ij,ij->i", np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                        nrm[faces[:, 0]]) > 0
    faces[~outward] = faces[~outward][:, ::-1]
    return pos, faces, nrm


def modes() -> GltfBuilder:
    """Every primitive mode: TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN (4 triangles each, the
    same 2 x 1 m strip of quads, non-indexed and indexed), and POINTS and LINES, which hold
    no triangles and are left out."""
    g = GltfBuilder()
    m = g.material(name="grey", pbrMetallicRoughness={"baseColorFactor": [.6, .6, .6, 1]})
    x = np.array([0.0, 0.5, 1.0])
    top, bottom = [[v, 0, -0.5] for v in x], [[v, 0, 0.5] for v in x]
    strip = np.array([p for pair in zip(bottom, top) for p in pair], np.float32)  # b0 t0 b1 ..
    triangles = [strip[[0, 2, 1]], strip[[1, 2, 3]], strip[[2, 4, 3]], strip[[3, 4, 5]]]
    prims = [
        g.primitive(np.concatenate(triangles), None, material=m),  # mode 4, no indices
        g.primitive(strip + [0, 0.01, 1.2], None, material=m, mode=5),
        g.primitive(strip + [0, 0.02, 2.4], np.array([0, 2, 4, 5, 3, 1]), material=m, mode=6),
        g.primitive(strip + [0, 0.03, 3.6], np.arange(6), material=m, mode=5),
        g.primitive(strip, None, material=m, mode=0),
        g.primitive(strip, np.arange(6), material=m, mode=1),
    ]
    # the fan's indices index a ring round its first vertex: 0 2 4 5 3 1 is a fan of 4
    g.node(name="modes", mesh=g.mesh(prims, "modes"))
    lit(g)
    return g


def sparse() -> GltfBuilder:
    """A floor whose positions are a sparse accessor over zeros: two corners given by the
    sparse values, the others substituted on a base view."""
    g = GltfBuilder()
    base = np.array([[-2, 0, -2], [2, 0, -2], [0, 0, 0], [-2, 0, 2]], np.float32)
    prim = g.primitive(base, [[0, 2, 1], [0, 3, 2]], [[0, 1, 0]] * 4)
    acc = g.tree["accessors"][prim["attributes"]["POSITION"]]
    values = np.array([[2, 0, 2]], np.float32)  # vertex 2 moved to the corner
    idx_view = len(g.tree["bufferViews"])
    g.accessor(np.array([2], np.uint32), "SCALAR")
    val_view = len(g.tree["bufferViews"])
    g.accessor(values, "VEC3")
    g.tree["accessors"] = g.tree["accessors"][:-2]  # the two views only, no accessors
    acc["sparse"] = {"count": 1, "indices": {"bufferView": idx_view, "componentType": 5125},
                     "values": {"bufferView": val_view}}
    acc["max"] = [2, 0, 2]
    g.node(name="floor", mesh=g.mesh([prim], "floor"))
    pos, faces, normals = box(1.0)
    g.node(name="box", translation=[0, 0.5, 0], mesh=g.mesh([g.primitive(pos, faces, normals)]))
    lit(g)
    return g


def quantized() -> GltfBuilder:
    """KHR_mesh_quantization: int16 normalized positions scaled back by the node, int8
    normalized normals, uint16 normalized texture coordinates."""
    g = GltfBuilder()
    g.tree["extensionsUsed"] = ["KHR_mesh_quantization"]
    g.tree["extensionsRequired"] = ["KHR_mesh_quantization"]
    pos, faces, normals = box(1.0)

    def raw(array, ctype: int, kind: str, normalized: bool, minmax: bool = False) -> int:
        array = np.ascontiguousarray(array)
        offset = len(g.blob)
        g.blob += array.tobytes()
        g.blob += b"\0" * (-len(g.blob) % 4)
        stride = array.strides[0]
        view = {"buffer": 0, "byteOffset": offset, "byteLength": array.nbytes,
                "byteStride": stride + (-stride % 4)}
        if stride % 4:  # the spec asks vertex strides in multiples of 4: pad each element
            padded = np.zeros((len(array), stride + (-stride % 4)), np.uint8)
            padded[:, :stride] = array.view(np.uint8).reshape(len(array), stride)
            g.blob[offset:] = padded.tobytes()
            g.blob += b"\0" * (-len(g.blob) % 4)
            view["byteLength"] = padded.nbytes
        g.tree["bufferViews"].append(view)
        acc = {"bufferView": len(g.tree["bufferViews"]) - 1, "componentType": ctype,
               "count": len(array), "type": kind, "normalized": normalized}
        if minmax:
            acc["min"] = array.min(axis=0).tolist()
            acc["max"] = array.max(axis=0).tolist()
        g.tree["accessors"].append(acc)
        return len(g.tree["accessors"]) - 1

    q = np.round(pos / 0.5 * 32767).astype(np.int16)  # [-0.5, 0.5] -> [-32767, 32767]
    n8 = np.round(normals * 127).astype(np.int8)
    attrs = {"POSITION": raw(q, 5122, "VEC3", True, minmax=True),
             "NORMAL": raw(n8, 5120, "VEC3", True)}
    indices = g.accessor(faces.astype(np.uint32).ravel(), "SCALAR", 34963)
    g.node(name="box", translation=[0, 0.5, 0], scale=[0.5, 0.5, 0.5],
           mesh=g.mesh([{"attributes": attrs, "indices": indices}], "box"))
    s = 2.0
    floor = g.primitive([[-s, 0, -s], [s, 0, -s], [s, 0, s], [-s, 0, s]],
                        [[0, 2, 1], [0, 3, 2]], [[0, 1, 0]] * 4)
    g.node(name="floor", mesh=g.mesh([floor], "floor"))
    lit(g)
    return g


def draco() -> GltfBuilder:
    """KHR_draco_mesh_compression (what three.js users ship): the box compressed by DracoPy,
    its accessors with no buffer views, as the extension asks."""
    import DracoPy

    g = GltfBuilder()
    pos, faces, _ = box(1.0)
    data = DracoPy.encode(pos + [0, 0.5, 0], faces)
    offset = len(g.blob)
    g.blob += data + b"\0" * (-len(data) % 4)
    g.tree["bufferViews"].append({"buffer": 0, "byteOffset": offset, "byteLength": len(data)})
    lo, hi = (pos + [0, 0.5, 0]).min(axis=0), (pos + [0, 0.5, 0]).max(axis=0)
    g.tree["accessors"] += [{"componentType": 5126, "count": len(pos), "type": "VEC3",
                             "min": lo.tolist(), "max": hi.tolist()},
                            {"componentType": 5125, "count": faces.size, "type": "SCALAR"}]
    n = len(g.tree["accessors"])
    g.tree["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    g.tree["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    prim = {"attributes": {"POSITION": n - 2}, "indices": n - 1, "extensions": {
        "KHR_draco_mesh_compression": {"bufferView": len(g.tree["bufferViews"]) - 1,
                                       "attributes": {"POSITION": 0}}}}
    g.node(name="box", mesh=g.mesh([prim], "box"))
    s = 2.0
    g.node(name="floor", mesh=g.mesh([g.primitive(
        [[-s, 0, -s], [s, 0, -s], [s, 0, s], [-s, 0, s]], [[0, 2, 1], [0, 3, 2]],
        [[0, 1, 0]] * 4)], "floor"))
    lit(g)
    return g


def png(rgba: np.ndarray) -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgba.astype(np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def embed_image(g: GltfBuilder, data: bytes) -> int:
    offset = len(g.blob)
    g.blob += data + b"\0" * (-len(data) % 4)
    g.tree["bufferViews"].append({"buffer": 0, "byteOffset": offset, "byteLength": len(data)})
    g.tree.setdefault("images", []).append({"bufferView": len(g.tree["bufferViews"]) - 1,
                                            "mimeType": "image/png"})
    g.tree.setdefault("textures", []).append({"source": len(g.tree["images"]) - 1})
    return len(g.tree["textures"]) - 1


def materials() -> GltfBuilder:
    """Metals and cut-outs on one floor-and-box scene: a metal box (metallicFactor 1: no
    diffuse), a metallicRoughness texture half metal, a MASK grille (alpha texture, bars half
    open), a BLEND pane, a KHR_texture_transform'ed checker and COLOR_0 vertex colours."""
    g = GltfBuilder()
    checker = (np.indices((8, 8)).sum(axis=0) % 2 * 200 + 30).astype(np.uint8)
    tex = embed_image(g, png(np.stack([checker] * 3 + [np.full((8, 8), 255)], axis=2)))
    half = np.zeros((8, 8, 4), np.uint8)
    half[..., 3] = 255
    half[:, 4:, 2] = 255  # blue = metalness: the right half metal
    mr = embed_image(g, png(half))
    bars = np.zeros((8, 8, 4), np.uint8)
    bars[..., :3] = 80
    bars[:, ::2, 3] = 255  # every other column solid: half open
    grille = embed_image(g, png(bars))
    g.tree["extensionsUsed"] = ["KHR_texture_transform"]
    mats = {
        "checker": g.material(name="checker", pbrMetallicRoughness={"baseColorTexture": {
            "index": tex, "extensions": {"KHR_texture_transform": {
                "scale": [4, 4], "rotation": 0.3, "offset": [0.1, 0]}}}}),
        "metal": g.material(name="metal", pbrMetallicRoughness={
            "baseColorFactor": [.9, .9, .9, 1], "metallicFactor": 1.0}),
        "half-metal": g.material(name="half-metal", pbrMetallicRoughness={
            "baseColorFactor": [.8, .8, .8, 1], "metallicFactor": 1.0,
            "metallicRoughnessTexture": {"index": mr}}),
        "grille": g.material(name="grille", alphaMode="MASK", alphaCutoff=0.5,
                             doubleSided=True, pbrMetallicRoughness={
                                 "baseColorTexture": {"index": grille}}),
        "pane": g.material(name="pane", alphaMode="BLEND", pbrMetallicRoughness={
            "baseColorFactor": [.7, .8, .9, 0.3]}),
    }
    s = 2.0
    uv = [[0, 0], [1, 0], [1, 1], [0, 1]]
    quad = [[0, 2, 1], [0, 3, 2]]
    g.node(name="floor", mesh=g.mesh([g.primitive(
        [[-s, 0, -s], [s, 0, -s], [s, 0, s], [-s, 0, s]], quad, [[0, 1, 0]] * 4, uv,
        material=mats["checker"])], "floor"))
    pos, faces, normals = box(0.8)
    for name, x in (("metal", -1.2), ("half-metal", 0.0)):
        p = g.primitive(pos, faces, normals, np.tile(uv, (6, 1)), material=mats[name])
        g.node(name=name, translation=[x, 0.4, -1.0], mesh=g.mesh([p], name))
    wall = [[-1, 0, 0], [1, 0, 0], [1, 1.5, 0], [-1, 1.5, 0]]
    g.node(name="grille", translation=[0, 0, 1.0], mesh=g.mesh([g.primitive(
        wall, [[0, 1, 2], [0, 2, 3]], [[0, 0, 1]] * 4, uv, material=mats["grille"])], "grille"))
    g.node(name="pane", translation=[1.5, 0, 0], rotation=[0, 0.7071068, 0, 0.7071068],
           mesh=g.mesh([g.primitive(wall, [[0, 1, 2], [0, 2, 3]], [[0, 0, 1]] * 4,
                                    material=mats["pane"])], "pane"))
    # COLOR_0 as normalized unsigned bytes (RGBA), as exporters write it
    cpos, cfaces, cnormals = box(0.5)
    colors = np.zeros((len(cpos), 4), np.uint8)
    colors[:, 3] = 255
    colors[:, 0] = (cpos[:, 0] > 0) * 255
    colors[:, 1] = (cpos[:, 1] > 0) * 255
    colors[:, 2] = 128
    prim = g.primitive(cpos, cfaces, cnormals)
    offset = len(g.blob)
    g.blob += colors.tobytes()
    g.tree["bufferViews"].append({"buffer": 0, "byteOffset": offset,
                                  "byteLength": colors.nbytes, "target": 34962})
    g.tree["accessors"].append({"bufferView": len(g.tree["bufferViews"]) - 1,
                                "componentType": 5121, "normalized": True,
                                "count": len(colors), "type": "VEC4"})
    prim["attributes"]["COLOR_0"] = len(g.tree["accessors"]) - 1
    g.node(name="painted", translation=[1.2, 0.25, -1.0], mesh=g.mesh([prim], "painted"))
    lit(g)
    return g


def tangent_space() -> GltfBuilder:
    """Materials read in tangent space on primitives without TANGENT: a normal-mapped floor
    (the validator warns that the viewer must make the tangents) and a box whose clearcoat
    has a normal map but the material none (Khronos's ClearCoatTest: an error)."""
    g = GltfBuilder()
    bumps = np.zeros((8, 8, 4), np.uint8)
    bumps[..., 0] = 128 + np.round(60 * np.sin(np.arange(8) / 8 * 2 * np.pi))[None, :]
    bumps[..., 1], bumps[..., 2], bumps[..., 3] = 128, 240, 255
    normal_map = embed_image(g, png(bumps))
    g.tree["extensionsUsed"] = ["KHR_materials_clearcoat"]
    bumpy = g.material(name="bumpy", normalTexture={"index": normal_map, "scale": 0.8})
    coated = g.material(name="coated", extensions={"KHR_materials_clearcoat": {
        "clearcoatFactor": 1.0, "clearcoatNormalTexture": {"index": normal_map}}})
    s = 2.0
    uv = [[0, 0], [1, 0], [1, 1], [0, 1]]
    g.node(name="floor", mesh=g.mesh([g.primitive(
        [[-s, 0, -s], [s, 0, -s], [s, 0, s], [-s, 0, s]], [[0, 2, 1], [0, 3, 2]],
        [[0, 1, 0]] * 4, uv, material=bumpy)], "floor"))
    pos, faces, normals = box(1.0)
    g.node(name="box", translation=[0, 0.5, 0], mesh=g.mesh([g.primitive(
        pos, faces, normals, np.tile(uv, (6, 1)), material=coated)], "box"))
    lit(g)
    return g


def trimesh_files() -> tuple[dict[str, bytes], dict[str, int]]:
    """The same little scene written by trimesh's exporters (another tool's writers): a
    textured ground, a cylinder and a capsule, as GLB and PLY, and the ground as OBJ (+ MTL +
    texture); and the triangles trimesh wrote into each."""
    import trimesh
    from PIL import Image
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    ground = trimesh.creation.box(extents=(4, 0.1, 4))
    ground.apply_translation((0, -0.05, 0))
    image = Image.fromarray((np.indices((16, 16)).sum(axis=0) % 2 * 180 + 40).astype(np.uint8))
    uv = ground.vertices[:, [0, 2]] / 4 + 0.5
    ground.visual = TextureVisuals(uv=uv, material=PBRMaterial(
        name="ground", baseColorTexture=image.convert("RGB"), metallicFactor=0.0))
    column = trimesh.creation.cylinder(radius=0.3, height=1.5, sections=24)
    column.apply_translation((-1, 0.75, 0))
    column.visual.face_colors = [200, 120, 80, 255]
    capsule = trimesh.creation.capsule(height=0.8, radius=0.3, count=[12, 12])
    capsule.apply_translation((1, 0.7, 0))
    scene = trimesh.Scene()
    for name, mesh in (("ground", ground), ("column", column), ("capsule", capsule)):
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    out = {"trimesh.glb": scene.export(file_type="glb")}
    counts = {"trimesh.glb": sum(len(m.faces) for m in (ground, column, capsule)),
              "trimesh.obj": len(ground.faces), "trimesh.ply": 0}
    obj = trimesh.exchange.obj.export_obj(ground, include_texture=True, mtl_name="trimesh.mtl",
                                          return_texture=True)
    text, files = obj if isinstance(obj, tuple) else (obj, {})
    out["trimesh.obj"] = text.encode()
    out.update({name: data for name, data in files.items()})
    merged = trimesh.util.concatenate([ground, column, capsule])
    out["trimesh.ply"] = merged.export(file_type="ply")
    counts["trimesh.ply"] = len(merged.faces)
    return out, counts


def meshopt_files() -> dict[str, bytes]:
    """EXT_meshopt_compression as meshoptimizer's own packer writes it (gltfpack, from
    web/node_modules; npm ci --prefix web): materials.glb compressed hard (the octahedral
    filter on normals, COLOR_0) and trimesh.glb (a cylinder's and a capsule's triangle codes),
    each beside the same quantization uncompressed (`*-twin.glb`), which the decoded file must
    equal. (Float attributes go through the exponential filter, which drops mantissa bits: no
    twin to equal; tests/scene/test_meshopt.py holds that filter to its formula.)"""
    import subprocess
    import tempfile

    gltfpack = HERE.parents[2] / "web" / "node_modules" / ".bin" / "gltfpack"
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, source, flags in (("meshopt.glb", "materials.glb", ["-cc"]),
                                    ("meshopt-trimesh.glb", "trimesh.glb", ["-c"])):
            for target, extra in ((name, flags), (name.replace(".glb", "-twin.glb"),
                                                  [f for f in flags if not f.startswith("-c")])):
                path = Path(tmp) / target
                subprocess.run([str(gltfpack), "-i", str(HERE / source), "-o", str(path),
                                "-kn", "-km", *extra], check=True, capture_output=True)
                out[target] = path.read_bytes()
    return out


def meshopt_v1(glb: bytes) -> bytes:
    """meshopt.glb with its first attribute stream marked as the codec's version 1 (0xa1),
    which EXT_meshopt_compression does not allow: refused by name, not decoded wrong."""
    import struct

    n = struct.unpack("<I", glb[12:16])[0]
    tree = json.loads(glb[20:20 + n])
    ext = next(v["extensions"]["EXT_meshopt_compression"] for v in tree["bufferViews"]
               if v.get("extensions", {}).get("EXT_meshopt_compression", {}).get("mode")
               == "ATTRIBUTES")
    at = 20 + n + 8 + ext.get("byteOffset", 0)
    assert glb[at] == 0xA0
    return glb[:at] + b"\xa1" + glb[at + 1:]


def broken() -> dict[str, bytes]:
    """Files that must be refused in one line naming the fault."""
    out = {}
    g = GltfBuilder()
    floor_and_box(g)
    lit(g)
    tree = json.loads(g.gltf())
    gltf1 = {"asset": {"version": "1.0"}, "meshes": {"m": {"primitives": []}},
             "scene": "s", "scenes": {"s": {"nodes": []}}}
    out["gltf-1.0.gltf"] = json.dumps(gltf1).encode()
    t = json.loads(json.dumps(tree))
    t["extensionsUsed"] = ["KHR_texture_basisu"]
    t["extensionsRequired"] = ["KHR_texture_basisu"]
    out["basisu-required.gltf"] = json.dumps(t).encode()
    t = json.loads(json.dumps(tree))
    t["accessors"][0]["count"] = 10 ** 6  # past its buffer view
    out["accessor-past-buffer.gltf"] = json.dumps(t).encode()
    t = json.loads(json.dumps(tree))
    t["accessors"][0]["type"] = "VEC7"
    out["unknown-accessor-type.gltf"] = json.dumps(t).encode()
    t = json.loads(json.dumps(tree))
    t["meshes"][0]["primitives"][0]["indices"] = 99
    out["missing-accessor.gltf"] = json.dumps(t).encode()
    glb = g.glb()
    out["truncated.glb"] = glb[: len(glb) // 2]
    out["not-a-glb.glb"] = b"PK\x03\x04" + b"\0" * 60
    out["bad-face.obj"] = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"
    out["header-only.ply"] = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n"
    return out


def main() -> None:
    manifest = {}

    def put(name: str, data: bytes | str, expect: dict) -> None:
        (HERE / name).write_bytes(data.encode() if isinstance(data, str) else data)
        if expect:
            manifest[name] = expect

    put("modes.gltf", modes().gltf(), {"bakes": True, "reads": True, "triangles": 16})
    put("sparse.gltf", sparse().gltf(), {"bakes": True, "reads": True, "triangles": 14,
                                           "reference": "sparse.gltf"})
    put("quantized.glb", quantized().glb(), {"bakes": True, "reads": True, "triangles": 14})
    put("draco.glb", draco().glb(), {"bakes": True, "reads": True, "triangles": 14})
    put("materials.glb", materials().glb(), {"bakes": True, "reads": True, "triangles": 42,
                                             "reference": "materials.glb"})
    put("tangent-space.gltf", tangent_space().gltf(), {"bakes": True, "reads": True,
                                                       "triangles": 14})
    files, counts = trimesh_files()
    for name, data in files.items():
        put(name, data, {})
    for name in ("trimesh.glb", "trimesh.obj", "trimesh.ply"):
        toml = name.replace(".", "-") + ".toml"
        # the OBJ and PLY are read and held to assimp; their bake is any scene's bake (the OBJ
        # corpus of tests/data/obj is baked in tests/output/test_gltf_export.py)
        put(toml, f'scene = "{name}"\n{SUN}', {"bakes": name.endswith(".glb"), "reads": True,
                                                "triangles": counts[name], "reference": name})
    refusals = {"gltf-1.0.gltf": "glTF 1.0: not supported",
                "basisu-required.gltf": "uses KHR_texture_basisu: not supported",
                "meshopt-v1.glb": "a later codec version",
                "accessor-past-buffer.gltf": "accessor 0: 1000000 elements need",
                "unknown-accessor-type.gltf": "type 'VEC7' is not one of",
                "missing-accessor.gltf": "accessor 99 does not exist",
                "truncated.glb": "the GLB is truncated",
                "not-a-glb.glb": "not a glTF 2.0 binary",
                "bad-face.obj": "a face names vertex 9 of 3",
                "header-only.ply": "it has no 'y' property"}
    meshopt = meshopt_files()
    for name, data in meshopt.items():
        if name.endswith("-twin.glb"):
            put(name, data, {})
        else:  # materials.glb brings its sun; trimesh.glb is lit by its scene file
            put(name, data, {"bakes": name == "meshopt.glb", "reads": True,
                             "triangles": {"meshopt.glb": 42, "meshopt-trimesh.glb":
                                           counts["trimesh.glb"]}[name],
                             "twin": name.replace(".glb", "-twin.glb")})
    for name, data in {**broken(), "meshopt-v1.glb": meshopt_v1(meshopt["meshopt.glb"])}.items():
        put(name, data, {"refused": refusals[name]})
    (HERE / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    print(f"{len(manifest)} files in {HERE}")


if __name__ == "__main__":
    main()
