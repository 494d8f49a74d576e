"""Baked scenes out as glTF 2.0 binaries (.glb). Two variants (docs/bake.md, docs/consume.md):

- `baked.glb`: the scene as it came in, with the lightmap. A glTF input keeps its node
  hierarchy and names, materials, textures, samplers, cameras and KHR_lights_punctual lights;
  its meshes are written again (the unwrap split vertices at chart borders) in each node's own
  space, with TEXCOORD_0 as given, the lightmap UVs as TEXCOORD_1, and TANGENT where a
  material reads a normal map in tangent space (gi.scene.tangents). Static materials name the
  lightmap through `MSFT_lightmap` (the extension Babylon.js's loader reads): an RGBM PNG,
  E = rgb * a * range in W/m^2, linear, with the range, the exposure and the quantity in the
  extension's `extras`. Dynamic meshes have no TEXCOORD_1, materials without the lightmap and
  `extras.gi.dynamic = true` on their node: an engine lights them, gi's web page from the probes
  (`extras.gi.probes` names the sidecar). A directional bake's static materials also name its
  L1 SH textures (signed RGBM, gi.scene.rgbm) in `extras.gi.directional`. What a re-written
  mesh cannot keep (skins, morph targets, animations, GPU instancing, compressed geometry) is
  dropped with a warning.
- `baked_unlit.glb`: `KHR_materials_unlit` with the outgoing radiance Le + rho E / pi,
  tone-mapped to sRGB, as the base colour on TEXCOORD_0 = the lightmap UVs, which any glTF
  viewer shows as baked.
"""

from __future__ import annotations

import base64
import copy
from dataclasses import dataclass

import numpy as np

from gi.core.color import srgb_encode
from gi.core.errors import GiError
from gi.core.rotation import look_rotation
from gi.core.fileio import png_bytes
from gi.scene.glb import GlbWriter
from gi.scene.gltf_file import gltf_uri_path, world_matrices
from gi.scene.model import GltfSource, Light, Material, Scene, normalize_rows
from gi.scene.rgbm import CoefficientTexture, Lightmap, directional_blocks
from gi.scene.tangents import corner_tangents, needs_tangents

GENERATOR = "gi (https://github.com/gi-toolkit/gi)"
YFOV_DEG = 50.0  # gi-view's and the web page's vertical field of view
# what re-written meshes cannot carry: dropped from the tree and from extensionsUsed/Required
GEOMETRY_EXTENSIONS = {"KHR_draco_mesh_compression", "EXT_meshopt_compression",
                       "KHR_mesh_quantization", "EXT_mesh_gpu_instancing"}


@dataclass
class Primitive:
    """One baked or dynamic primitive: unindexed world-space triangle corners."""

    name: str
    node: int | None  # the source glTF node (GltfSource), None: a new node
    material: int  # index into Scene.materials
    positions: np.ndarray  # (3F, 3)
    normals: np.ndarray  # (3F, 3) unit
    uv0: np.ndarray | None  # (3F, 2) the material's texture coordinates, glTF convention
    uv1: np.ndarray | None  # (3F, 2) lightmap UVs in [0, 1] of its page; None: dynamic
    dynamic: bool = False
    page: int = 0  # the lightmap page its UVs are on (gi.atlas.uv: atlas pages)


# --- baked.glb ----------------------------------------------------------------------------


def baked_glb(scene: Scene, prims: list[Primitive], lightmaps: list[Lightmap],
              probes: str | None = None,
              directional: tuple[str, list[list[CoefficientTexture]]] | None = None
              ) -> tuple[bytes, list[str]]:
    """The lightmapped .glb and what it had to leave out of the source; `lightmaps` one a page
    (a material on several pages is written once a page, each naming its page's texture);
    `directional`: (mode, each page's SH coefficient textures), which every static material
    names in its `extras.gi.directional` (docs/consume.md)."""
    warnings: list[str] = []
    src = scene.source
    g = GlbWriter(_base_tree(src, warnings) if src is not None else _new_tree())
    g.tree["asset"]["generator"] = GENERATOR
    if src is not None:
        _copy_images(g, src, warnings)
    else:
        _materials(g, scene.materials)
    lm_sampler = g.linear_clamp_sampler()
    extensions = []
    for page, lightmap in enumerate(lightmaps):
        suffix = f" page {page}" if len(lightmaps) > 1 else ""
        lm_image = g.image(lightmap.png, "image/png", f"gi lightmap{suffix} (RGBM)")
        lm_texture = g.texture(lm_image, lm_sampler, f"gi lightmap{suffix}")
        extensions.append({
            "lightmapTexture": {"index": lm_texture, "texCoord": 1},
            "extras": {"encoding": "RGBM", "range": lightmap.range, "decode": "rgb * a * range",
                       "quantity": "irradiance E, linear RGB", "units": "W/m^2",
                       "exposure": lightmap.exposure,
                       **({"page": page} if len(lightmaps) > 1 else {})}})
    lit = _MaterialMap(g, scene.materials, extensions,
                       {p.material for p in prims if not p.dynamic},
                       directional_blocks(g, lm_sampler, *directional) if directional else None)
    by_node: dict[int, list[dict]] = {}
    worlds = world_matrices(g.tree["nodes"])  # once: a node's chain walked per mesh was
    for prim in prims:                          # quadratic in a big scene's nodes
        node = prim.node if src is not None and prim.node is not None else \
            _new_node(g, prim.name)
        world = worlds[node] if node < len(worlds) else np.eye(4)  # a new node: a bare root
        by_node.setdefault(node, []).append(_primitive(g, prim, world, lit, warnings))
        if prim.dynamic:
            _gi_extras(g.tree["nodes"][node])["dynamic"] = True
    for node, primitives in by_node.items():
        g.tree.setdefault("meshes", []).append(
            {"name": g.tree["nodes"][node].get("name", f"node {node}"), "primitives": primitives})
        g.tree["nodes"][node]["mesh"] = len(g.tree["meshes"]) - 1
    _lights(g, [light for light in scene.lights if light.node is None or src is None])
    if not g.tree.get("cameras") and scene.camera is not None:
        _camera(g, *scene.camera)
    _extensions_used(g, ["MSFT_lightmap"])
    _gi_extras(g.tree)["exposure"] = lightmaps[0].exposure
    if probes:
        _gi_extras(g.tree)["probes"] = probes
    return g.bytes(), warnings


def _gi_extras(obj: dict) -> dict:
    """obj's extras.gi, made where missing (a source's extras that are not objects give way:
    the spec allows any JSON there, gi needs an object)."""
    if not isinstance(obj.get("extras"), dict):
        obj["extras"] = {}
    if not isinstance(obj["extras"].get("gi"), dict):
        obj["extras"]["gi"] = {}
    return obj["extras"]["gi"]


def _new_tree() -> dict:
    return {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": []}], "nodes": []}


def _base_tree(src: GltfSource, warnings: list[str]) -> dict:
    """The source's JSON without its geometry: nodes, scenes, materials, textures, samplers,
    cameras and extensions stay; meshes, accessors, buffers and what depends on them go."""
    tree = copy.deepcopy(src.tree)
    dropped = [key for key in ("animations", "skins") if tree.pop(key, None)]
    for key in ("meshes", "accessors", "bufferViews", "buffers"):
        tree.pop(key, None)
    for node in tree.get("nodes", []):
        node.pop("mesh", None)
        if node.pop("skin", None) is not None or node.pop("weights", None) is not None:
            dropped.append("skinning")
        for ext in GEOMETRY_EXTENSIONS & set(node.get("extensions", {})):
            del node["extensions"][ext]
            dropped.append(ext)
    for key in ("extensionsUsed", "extensionsRequired"):
        if key in tree:
            gone = GEOMETRY_EXTENSIONS & set(tree[key])
            dropped += sorted(gone)
            tree[key] = [e for e in tree[key] if e not in gone]
    if not tree.get("scenes"):
        roots = set(range(len(tree.get("nodes", [])))) - {
            c for n in tree.get("nodes", []) for c in n.get("children", [])}
        tree["scenes"], tree["scene"] = [{"nodes": sorted(roots)}], 0
    tree.setdefault("nodes", [])
    if dropped:
        warnings.append("baked.glb: the meshes are written again, without "
                        + ", ".join(sorted(set(dropped))))
    return tree


def _source_bytes(src: GltfSource, uri: str) -> bytes:
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    return gltf_uri_path(src.folder, uri, src.allow_outside).read_bytes()


def _copy_images(g: GlbWriter, src: GltfSource, warnings: list[str]) -> None:
    """Every source image into the one buffer (a .glb must not depend on files beside it)."""
    images, g.tree["images"] = g.tree.get("images", []), []
    views = src.tree.get("bufferViews", [])
    buffers = src.tree.get("buffers", [])
    for i, image in enumerate(images):
        try:
            if "bufferView" in image:
                view = views[image["bufferView"]]
                buf = buffers[view.get("buffer", 0)]
                data = (src.binary if "uri" not in buf else _source_bytes(src, buf["uri"]))
                start = view.get("byteOffset", 0)
                blob = bytes(data[start: start + view["byteLength"]])
            else:
                blob = _source_bytes(src, image["uri"])
        except (OSError, GiError, IndexError, KeyError, TypeError, ValueError):
            warnings.append(f"baked.glb: image {i} could not be read: a white pixel instead")
            blob = png_bytes(np.full((1, 1, 3), 255, np.uint8))
        mime = image.get("mimeType") or ("image/png" if blob[:4] == b"\x89PNG" else
                                         "image/webp" if blob[8:12] == b"WEBP" else "image/jpeg")
        g.image(blob, mime, image.get("name"))


def _materials(g: GlbWriter, materials: list[Material]) -> None:
    """glTF materials for a scene that did not come from glTF (OBJ, PLY, builtin)."""
    out = g.tree.setdefault("materials", [])
    sampler = None
    for m in materials:
        pbr = {"baseColorFactor": [*np.clip(m.albedo, 0, 1).tolist(), 1.0],
               "metallicFactor": 0.0, "roughnessFactor": 1.0}
        if m.albedo_texture is not None:
            sampler = g.linear_clamp_sampler() if sampler is None else sampler
            img = g.image(png_bytes(np.round(255 * srgb_encode(np.clip(
                m.albedo_texture, 0, 1))).astype(np.uint8)), "image/png")
            pbr["baseColorTexture"] = {"index": g.texture(img, sampler)}
        spec = {"name": m.name, "pbrMetallicRoughness": pbr, "doubleSided": bool(m.double_sided)}
        strength = float(np.max(m.emission))
        if strength > 0:
            spec["emissiveFactor"] = (np.asarray(m.emission) / max(strength, 1.0)).tolist()
            if strength > 1.0:
                spec["extensions"] = {"KHR_materials_emissive_strength": {
                    "emissiveStrength": strength}}
                _extensions_used(g, ["KHR_materials_emissive_strength"])
        out.append(spec)


class _MaterialMap:
    """Output material indices: a static primitive's material with its page's lightmap
    extension (a copy for each further page it is used on); a dynamic one's without (a copy
    where a static primitive shares it); gi's stand-in for the glTF default material made real
    where a primitive used it."""

    def __init__(self, g: GlbWriter, materials: list[Material], lightmaps: list[dict],
                 static_materials: set[int], directional: list[dict] | None = None):
        self.g, self.materials, self.lightmaps = g, materials, lightmaps
        self.directional = directional  # extras.gi.directional a page
        self.static_materials = static_materials
        self.made: dict[tuple[int, bool, int], int] = {}
        self.lit: dict[int, int] = {}  # the page each source material's lightmap names

    def index(self, material: int, dynamic: bool, page: int = 0) -> int:
        key = (material, dynamic, page)
        if key not in self.made:
            out = self.g.tree.setdefault("materials", [])
            if material >= len(out):  # the glTF default material gi baked as white diffuse
                out.append({"name": self.materials[material].name, "pbrMetallicRoughness": {
                    "metallicFactor": 0.0, "roughnessFactor": 1.0}})
                material = len(out) - 1
            if not dynamic and self.lit.setdefault(material, page) != page:
                out.append(copy.deepcopy(out[material]))  # the same material on another page
                out[-1]["name"] = f"{out[material].get('name', 'material')} (page {page})"
                material = len(out) - 1
                self.lit[material] = page
            if dynamic and material in self.static_materials:
                out.append(copy.deepcopy(out[material]))
                out[-1]["name"] = f"{out[material].get('name', 'material')} (dynamic)"
                out[-1].get("extensions", {}).pop("MSFT_lightmap", None)
                if out[-1].get("extensions") == {}:
                    del out[-1]["extensions"]
                out[-1].get("extras", {}).get("gi", {}).pop("directional", None)
                material = len(out) - 1
            elif not dynamic:
                out[material].setdefault("extensions", {})["MSFT_lightmap"] = \
                    self.lightmaps[page]
                if self.directional:
                    _gi_extras(out[material])["directional"] = self.directional[page]
            self.made[key] = material
        return self.made[key]


def _primitive(g: GlbWriter, prim: Primitive, world: np.ndarray, materials: _MaterialMap,
               warnings: list[str]) -> dict:
    """Indexed attributes in the node's own space; TEXCOORD_0 is always there when TEXCOORD_1
    is (the validator's semantic continuity): the lightmap UVs stand in where none were given."""
    linear = world[:3, :3]
    if abs(np.linalg.det(linear)) < 1e-12:
        warnings.append(f"baked.glb: node of {prim.name!r} has a singular transform: its "
                        "mesh is written in world space under it")
        world, linear = np.eye(4), np.eye(3)
    inv = np.linalg.inv(world)
    pos = prim.positions @ inv[:3, :3].T + inv[:3, 3]
    nrm = normalize_rows(prim.normals @ linear)  # n_local ~ M^T n_world
    uv0 = prim.uv0 if prim.uv0 is not None else prim.uv1
    corners = np.arange(len(pos)).reshape(-1, 3)
    if np.linalg.det(linear) < 0:  # a mirroring node flips the winding back (spec 3.7.4)
        corners = corners[:, ::-1]
    material = materials.index(prim.material, prim.dynamic, prim.page)
    columns = [pos, nrm] + [a for a in (uv0, prim.uv1) if a is not None]
    tangent = needs_tangents(g.tree["materials"][material])
    if tangent:  # in the node's space, as written; without UVs, any frame the validator takes
        columns.append(corner_tangents(pos, nrm, uv0 if uv0 is not None else 0 * pos[:, :2]))
    rows = np.concatenate(columns, axis=1).astype(np.float32)[corners.ravel()]
    unique, index = np.unique(rows, axis=0, return_inverse=True)
    attrs = {"POSITION": g.accessor(unique[:, 0:3], "VEC3"),
             "NORMAL": g.accessor(normalize_rows(unique[:, 3:6].astype(float)), "VEC3")}
    if uv0 is not None:
        attrs["TEXCOORD_0"] = g.accessor(unique[:, 6:8], "VEC2")
    if prim.uv1 is not None:
        attrs["TEXCOORD_1"] = g.accessor(unique[:, 8:10], "VEC2")
    if tangent:
        tangents = unique[:, -4:].astype(float)
        tangents[:, :3] = normalize_rows(tangents[:, :3])
        attrs["TANGENT"] = g.accessor(tangents, "VEC4")
    return {"attributes": attrs, "indices": g.indices(index.ravel(), len(unique)),
            "material": material}


def _new_node(g: GlbWriter, name: str, **fields) -> int:
    g.tree["nodes"].append({"name": name, **fields})
    index = len(g.tree["nodes"]) - 1
    g.tree["scenes"][g.tree.get("scene", 0)]["nodes"].append(index)
    return index


def _lights(g: GlbWriter, lights: list[Light]) -> None:
    """KHR_lights_punctual lights and nodes for the lights the source did not hold."""
    if not lights:
        return
    specs = g.tree.setdefault("extensions", {}).setdefault(
        "KHR_lights_punctual", {}).setdefault("lights", [])
    for light in lights:
        spec = {"type": light.kind, "color": np.asarray(light.color, float).tolist(),
                "intensity": float(light.intensity)}
        if light.name:
            spec["name"] = light.name
        if light.range is not None and light.kind != "directional":
            spec["range"] = float(light.range)
        if light.kind == "spot":
            spec["spot"] = {"innerConeAngle": float(light.inner_cone),
                            "outerConeAngle": float(light.outer_cone)}
        if light.kind == "directional":  # gi.scene.gltf reads it back
            spec["extras"] = {"angular_diameter": float(light.angular_diameter)}
        specs.append(spec)
        fields = {"extensions": {"KHR_lights_punctual": {"light": len(specs) - 1}}}
        if light.kind != "point" and np.linalg.norm(light.direction) > 0:
            fields["rotation"] = look_rotation(np.asarray(light.direction, float))
        if light.kind != "directional":
            fields["translation"] = np.asarray(light.position, float).tolist()
        _new_node(g, light.name or f"{light.kind} light", **fields)
    _extensions_used(g, ["KHR_lights_punctual"])


def _camera(g: GlbWriter, eye, target) -> None:
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    distance = float(np.linalg.norm(target - eye))
    g.tree.setdefault("cameras", []).append({"name": "gi preview", "type": "perspective",
                                             "perspective": {"yfov": float(np.radians(YFOV_DEG)),
                                                             "znear": 0.01 * distance,
                                                             "zfar": 1000.0 * distance}})
    _new_node(g, "gi preview camera", camera=len(g.tree["cameras"]) - 1,
              translation=eye.tolist(), rotation=look_rotation(target - eye))


def _extensions_used(g: GlbWriter, names: list[str]) -> None:
    used = g.tree.setdefault("extensionsUsed", [])
    used += [n for n in names if n not in used]


# --- baked_unlit.glb ----------------------------------------------------------------------


def unlit_glb(prims: list[Primitive], radiance_srgb8: list[np.ndarray]) -> bytes:
    """The static primitives with the tone-mapped radiance (one image a page) as an unlit
    base colour, a material a page."""
    g = GlbWriter(_new_tree())
    g.tree["asset"]["generator"] = GENERATOR
    materials, sampler = [], None
    for page, image in enumerate(radiance_srgb8):
        rgba = np.concatenate([image, np.full(image.shape[:2] + (1,), 255, np.uint8)], axis=-1)
        img = g.image(png_bytes(rgba), "image/png")
        sampler = g.linear_clamp_sampler() if sampler is None else sampler
        materials.append({
            "name": "baked" if page == 0 else f"baked page {page}",
            "extensions": {"KHR_materials_unlit": {}},
            "pbrMetallicRoughness": {"baseColorTexture": {"index": g.texture(img, sampler)},
                                     "metallicFactor": 0.0}})
    g.tree["materials"] = materials
    _extensions_used(g, ["KHR_materials_unlit"])
    for prim in prims:
        if prim.dynamic:
            continue
        attrs = {"POSITION": g.accessor(prim.positions, "VEC3"),
                 "NORMAL": g.accessor(prim.normals, "VEC3"),
                 "TEXCOORD_0": g.accessor(prim.uv1, "VEC2")}
        g.tree.setdefault("meshes", []).append(
            {"name": prim.name, "primitives": [{"attributes": attrs, "material": prim.page}]})
        _new_node(g, prim.name, mesh=len(g.tree["meshes"]) - 1)
    return g.bytes()
