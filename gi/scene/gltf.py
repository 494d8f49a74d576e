"""glTF 2.0 scenes in: gi's own reader (the file's data through gi.scene.gltf_file), read as
the specification says and three.js's GLTFLoader reads it.

- Primitives (§3.7.2): TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN; POINTS and LINES are
  ignored with a warning. `KHR_draco_mesh_compression` decodes through DracoPy. Attributes:
  POSITION, NORMAL (none: flat normals, as §3.7.2.1 asks), TEXCOORD_0, TEXCOORD_1 (the
  lightmap UVs), COLOR_0 (linear, multiplying the base colour). A node's transform places its
  meshes; a mirroring one flips their winding so that the front stays the front.
- Materials: baseColorFactor and its texture (sRGB), metallicFactor (default 1, as the spec
  and three.js have it) and the metallicRoughness texture's blue channel, which make the
  diffuse albedo baseColor x (1 - metallic); emissiveFactor x
  `KHR_materials_emissive_strength` and its texture, doubleSided; the base colour texture's
  `KHR_texture_transform` applied to its texture coordinates.
- Cut-outs: alphaMode MASK (alphaCutoff) and BLEND, alpha = baseColorFactor's alpha x the
  base colour texture's (gi.trace.cutout makes holes of them in every visibility test).
- Lights (`KHR_lights_punctual`) and the first camera, placed by their nodes; a directional
  light's disc from its `extras.angular_diameter` (radians; default the sun's 0.53 degrees).
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from gi.core.errors import GiError
from gi.core.limits import MAX_INSTANCES
from gi.scene.glb import split_glb
from gi.scene.gltf_file import (
    COMPONENTS,
    FAN,
    STRIP,
    TRIANGLES,
    GltfFile,
    gltf_uri_path,
    items_of,
    primitive_triangles,
    scene_nodes,
)
from gi.scene.model import (SUN_ANGULAR_DIAMETER, GltfSource, Light, Material, Mesh, Scene,
                            clean_mesh, normalize_rows)
from gi.scene.texture import image_alpha, srgb_to_linear


def read_gltf(path: Path, allow_outside: bool = False) -> Scene:
    """The scene of a .gltf or .glb file (its default scene)."""
    raw = path.read_bytes()
    if path.suffix.lower() == ".glb":
        tree, binary = split_glb(raw)
    else:
        try:
            tree, binary = json.loads(raw.decode("utf-8-sig")), None
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            raise GiError(f"not glTF JSON ({err})") from None
    gltf = GltfFile(tree, binary, path.parent, allow_outside)
    _check_instances(tree)
    _check_uris(tree, path.parent, allow_outside)
    reader = _Reader(gltf)
    return reader.scene(path.stem)


def _check_instances(tree: dict) -> None:
    """Refuse a node graph that instances more meshes than gi handles, before walking it."""
    count = sum(1 for n in items_of(tree, "nodes") if isinstance(n, dict) and "mesh" in n)
    if count > MAX_INSTANCES:
        raise GiError(f"{count:,} mesh instances: gi loads at most {MAX_INSTANCES:,} (merge "
                      "them into fewer meshes)")


def _check_uris(tree: dict, folder: Path, allow_outside: bool) -> None:
    """A glTF's buffers and images by URI, checked before any file is read."""
    for key in ("buffers", "images"):
        for item in items_of(tree, key):
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:"):
                gltf_uri_path(folder, uri, allow_outside, f"{key[:-1]} uri")


def texture_transform(info: dict) -> np.ndarray | None:
    """The 3 x 3 matrix of a textureInfo's KHR_texture_transform (None: none), uv' = M uv:
    translation x rotation x scale, as the extension's specification writes it."""
    ext = info.get("extensions", {}).get("KHR_texture_transform") if isinstance(info, dict) \
        else None
    if not isinstance(ext, dict):
        return None
    (ox, oy), r, (sx, sy) = ext.get("offset", [0, 0]), float(ext.get("rotation", 0.0)), \
        ext.get("scale", [1, 1])
    c, s = np.cos(r), np.sin(r)
    return np.array([[1, 0, ox], [0, 1, oy], [0, 0, 1.0]]) @ \
        np.array([[c, s, 0], [-s, c, 0], [0, 0, 1.0]]) @ np.diag([sx, sy, 1.0])


class _Reader:
    """One file's scene, read once: its images decoded as materials ask for them."""

    def __init__(self, gltf: GltfFile):
        self.gltf, self.tree = gltf, gltf.tree
        self.warnings: list[str] = []
        self.images: dict[int, object] = {}
        self.where = "the file"  # what is being read, for a fault's message

    def scene(self, name: str) -> Scene:
        try:
            return self._scene(name)
        except GiError as err:
            raise GiError(f"{self.where}: {err}" if self.where != "the file" else str(err)) \
                from None
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as err:
            raise GiError(f"{self.where}: malformed ({err})") from None

    def _scene(self, name: str) -> Scene:
        specs = items_of(self.tree, "materials")
        materials = [self.material(i, s) for i, s in enumerate(specs)]
        default = len(materials)
        # the glTF default material (§3.9.6): white, metallicFactor 1 as every omitted one
        materials.append(Material("default", np.full(3, 1.0), np.zeros(3), metallic=1.0))
        nodes = items_of(self.tree, "nodes")
        placed = scene_nodes(self.tree)
        meshes, skipped = [], 0
        for i, world in placed:
            node = nodes[i] if isinstance(nodes[i], dict) else {}
            if "mesh" not in node:
                continue
            mesh_spec = self.gltf.item("meshes", node["mesh"])
            owner = node.get("name") or f"node {i}"
            for p, prim in enumerate(items_of(mesh_spec, "primitives")):
                self.where = f"mesh {node['mesh']} primitive {p}"
                arrays = self.primitive(prim)
                if arrays is None:
                    skipped += 1
                    continue
                material = prim.get("material", default)
                if material != default:
                    self.gltf.item("materials", material)  # one that is not there: a fault
                mesh = _world_mesh(arrays, world, owner, material,
                                   texture_transform(_base_texture(specs, material)))
                mesh.node = i
                extras = node.get("extras")
                mark = extras.get("gi") if isinstance(extras, dict) else None
                mesh.dynamic = isinstance(mark, dict) and mark.get("dynamic") is True
                if (mesh := clean_mesh(mesh, self.warnings)) is not None:
                    meshes.append(mesh)
        self.where = "the file"
        if skipped:
            self.warnings.append(f"{skipped} primitives are points or lines: ignored")
        if all(m.material != default for m in meshes):
            materials.pop()  # the glTF default material only where a primitive has none
        return Scene(name, meshes, materials, self.lights(placed), warnings=self.warnings,
                     camera=_camera(nodes, placed),
                     source=GltfSource(self.tree, self.gltf.binary, self.gltf.folder,
                                       self.gltf.allow_outside))

    # --- primitives -----------------------------------------------------------------------

    def primitive(self, prim: dict) -> dict[str, np.ndarray] | None:
        """A primitive's vertex attributes and (F, 3) `faces`; None for points and lines."""
        mode = prim.get("mode", TRIANGLES)
        if mode not in (TRIANGLES, STRIP, FAN):
            if mode in (0, 1, 2, 3):
                return None
            raise GiError(f"mode {mode!r} is not a glTF primitive mode")
        attributes = prim.get("attributes", {})
        if not isinstance(attributes, dict) or "POSITION" not in attributes:
            raise GiError("a primitive without POSITION")
        draco = prim.get("extensions", {}).get("KHR_draco_mesh_compression")
        if draco is not None:
            arrays, index = self.draco(draco, attributes)
        else:
            arrays = {name: self.gltf.accessor(attributes[name]) for name in
                      ("POSITION", "NORMAL", "TEXCOORD_0", "TEXCOORD_1", "COLOR_0")
                      if name in attributes}
            index = None
            if "indices" in prim:
                index = self.gltf.accessor(prim["indices"])[:, 0].astype(np.int64)
        count = len(arrays["POSITION"])
        for name, values in arrays.items():
            if len(values) != count:
                raise GiError(f"{name} has {len(values)} values for {count} positions")
        if index is None:
            index = np.arange(count, dtype=np.int64)
        elif len(index) and (index.min() < 0 or index.max() >= count):
            raise GiError(f"indices accessor {prim.get('indices')}: index {int(index.max())} "
                          f"past the {count} vertices")
        arrays["faces"] = primitive_triangles(mode, index)
        return arrays

    def draco(self, ext: dict, attributes: dict) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """KHR_draco_mesh_compression: the attributes by their Draco ids, each then read as
        its accessor says (normalized integers mapped as the spec maps them)."""
        try:
            import DracoPy
        except ImportError:
            raise GiError("uses KHR_draco_mesh_compression and DracoPy is not installed: pip "
                          "install DracoPy") from None
        data, _ = self.gltf.view(ext.get("bufferView"))
        try:
            decoded = DracoPy.decode(data)
        except Exception as err:  # noqa: BLE001 - the decoder raises its own kinds
            raise GiError(f"KHR_draco_mesh_compression: cannot decode ({err})") from None
        arrays = {}
        for name, uid in ext.get("attributes", {}).items():
            if name not in ("POSITION", "NORMAL", "TEXCOORD_0", "TEXCOORD_1", "COLOR_0"):
                continue
            found = decoded.get_attribute_by_unique_id(uid)
            if found is None:
                raise GiError(f"KHR_draco_mesh_compression: no attribute {uid} for {name}")
            values = np.asarray(found["data"], np.float64).reshape(len(found["data"]), -1)
            spec = self.gltf.item("accessors", attributes[name]) if name in attributes else {}
            ctype = COMPONENTS.get(spec.get("componentType"))
            if spec.get("normalized") and ctype is not None and np.dtype(ctype).kind in "iu":
                top = float(np.iinfo(ctype).max)
                values = np.maximum(values / top, -1.0)
            arrays[name] = values
        if "POSITION" not in arrays:
            raise GiError("KHR_draco_mesh_compression: no POSITION")
        return arrays, np.asarray(decoded.faces, np.int64).reshape(-1)

    # --- materials ------------------------------------------------------------------------

    def material(self, index: int, spec) -> Material:
        self.where = f"material {index}"
        spec = spec if isinstance(spec, dict) else {}
        pbr = spec.get("pbrMetallicRoughness", {})
        name = spec.get("name") or f"material {index}"
        albedo = np.asarray(pbr.get("baseColorFactor", [1, 1, 1, 1])[:3], float)
        strength = spec.get("extensions", {}).get("KHR_materials_emissive_strength", {}).get(
            "emissiveStrength", 1.0)
        emission = np.asarray(spec.get("emissiveFactor", [0, 0, 0]), float) * float(strength)
        textures = {}
        for key, owner in (("baseColorTexture", pbr), ("emissiveTexture", spec)):
            image = self.texture_image(owner[key]) if key in owner else None
            if key in owner and image is None:
                self.warnings.append(f"material {name!r}: its {key} could not be loaded: "
                                     "using the factor")
            textures[key] = srgb_to_linear(image) if image is not None else None
        base, emissive = pbr.get("baseColorTexture"), spec.get("emissiveTexture")
        if base is not None and emissive is not None and not np.array_equal(
                texture_transform(base), texture_transform(emissive)):
            self.warnings.append(f"material {name!r}: its emissive texture's transform differs "
                                 "from the base colour's: the base colour's used for both")
        if spec.get("extensions", {}).get("KHR_materials_pbrSpecularGlossiness") and not pbr:
            self.warnings.append(f"material {name!r}: specular-glossiness only: base colour "
                                 "taken as 1")
        metal_texture = None
        if "metallicRoughnessTexture" in pbr:  # metalness in blue, linear (not sRGB)
            image = self.texture_image(pbr["metallicRoughnessTexture"])
            if image is None:
                self.warnings.append(f"material {name!r}: its metallicRoughnessTexture could "
                                     "not be loaded: using the factor")
            else:
                metal_texture = np.asarray(image.convert("RGB"), np.float32)[..., 2] / 255.0
        mode = spec.get("alphaMode", "OPAQUE")
        if mode not in ("OPAQUE", "MASK", "BLEND"):
            raise GiError(f"alphaMode {mode!r} is not OPAQUE, MASK or BLEND")
        image = self.texture_image(pbr["baseColorTexture"]) \
            if mode != "OPAQUE" and "baseColorTexture" in pbr else None
        alpha_texture = image_alpha(image) if image is not None else None
        factor = pbr.get("baseColorFactor", [1, 1, 1, 1])
        return Material(name, albedo, emission, textures["baseColorTexture"],
                        textures["emissiveTexture"], bool(spec.get("doubleSided", False)),
                        float(pbr.get("metallicFactor", 1.0)), metal_texture, mode,
                        float(spec.get("alphaCutoff", 0.5)),
                        float(factor[3]) if len(factor) > 3 else 1.0, alpha_texture)

    def texture_image(self, info: dict):
        """The PIL image a textureInfo names (None where it cannot be read)."""
        from PIL import Image, UnidentifiedImageError

        try:
            texture = self.gltf.item("textures", info.get("index"))
            source = texture.get("source")
            for ext in texture.get("extensions", {}).values():  # EXT_texture_webp and kin
                if isinstance(ext, dict) and source is None:
                    source = ext.get("source")
            if source not in self.images:
                spec = self.gltf.item("images", source)
                if "bufferView" in spec:
                    data = self.gltf.view(spec["bufferView"])[0]
                else:
                    data = self.gltf.uri_bytes(spec.get("uri"), f"image {source}")
                image = Image.open(io.BytesIO(data))
                image.load()
                self.images[source] = image
            return self.images[source]
        except (GiError, OSError, UnidentifiedImageError, AttributeError):
            return None

    # --- lights ---------------------------------------------------------------------------

    def lights(self, placed: list[tuple[int, np.ndarray]]) -> list[Light]:
        specs = self.tree.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
        nodes = items_of(self.tree, "nodes")
        out = []
        for i, world in placed:
            node = nodes[i] if isinstance(nodes[i], dict) else {}
            ref = node.get("extensions", {}).get("KHR_lights_punctual", {}).get("light")
            if ref is None:
                continue
            name = node.get("name") or f"node {i}"
            if not isinstance(ref, int) or not 0 <= ref < len(specs):
                raise GiError(f"node {name!r} refers to light {ref}, which does not exist")
            spec = specs[ref]
            kind = spec.get("type")
            if kind not in ("directional", "point", "spot"):
                raise GiError(f"light {ref} has unknown type {kind!r}")
            direction = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
            spot = spec.get("spot", {})
            out.append(Light(
                kind=kind, color=np.asarray(spec.get("color", [1.0, 1.0, 1.0]), float),
                intensity=float(spec.get("intensity", 1.0)), position=world[:3, 3].copy(),
                direction=direction / length if (length := np.linalg.norm(direction)) > 0
                else np.zeros(3),  # zero scale: no direction (gi.scene.validate says so)
                name=spec.get("name") or name, node=i, range=spec.get("range"),
                inner_cone=float(spot.get("innerConeAngle", 0.0)),
                outer_cone=float(spot.get("outerConeAngle", np.pi / 4)),
                angular_diameter=_angular_diameter(spec, ref)))
        return out


def _angular_diameter(spec: dict, ref: int) -> float:
    """A directional light's disc, radians as glTF gives angles: `extras.angular_diameter`
    (gi's key: KHR_lights_punctual's lights have no size), else the sun's 0.53 degrees."""
    extras = spec.get("extras")
    value = extras.get("angular_diameter") if isinstance(extras, dict) else None
    if value is None:
        return SUN_ANGULAR_DIAMETER
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise GiError(f"light {ref}: extras.angular_diameter must be a number (radians)")
    return float(value)  # its range: gi.scene.validate


def _base_texture(specs: list, material) -> dict:
    spec = specs[material] if isinstance(material, int) and 0 <= material < len(specs) else {}
    pbr = spec.get("pbrMetallicRoughness", {}) if isinstance(spec, dict) else {}
    return pbr.get("baseColorTexture", {}) if isinstance(pbr, dict) else {}


def _camera(nodes: list, placed: list[tuple[int, np.ndarray]]) -> tuple | None:
    """(eye, target) of the first node with a camera: its origin, looking down its -Z."""
    for i, world in placed:
        if isinstance(nodes[i], dict) and "camera" in nodes[i]:
            eye, forward = world[:3, 3], world[:3, :3] @ np.array([0.0, 0.0, -1.0])
            ok = np.all(np.isfinite(forward)) and np.linalg.norm(forward) > 0
            return (eye.copy(), eye + forward / np.linalg.norm(forward)) if ok else None
    return None


def _world_mesh(arrays: dict[str, np.ndarray], transform: np.ndarray, name: str,
                material: int, uv_transform: np.ndarray | None) -> Mesh:
    v = arrays["POSITION"][:, :3]
    positions = v @ transform[:3, :3].T + transform[:3, 3]
    normals = None  # none given: clean_mesh makes the flat normals glTF asks for
    if "NORMAL" in arrays:
        # normals transform by the inverse transpose (non-uniform scale, mirroring); zero or
        # broken ones stay so, for clean_mesh to replace with the surface's own and say so
        n = arrays["NORMAL"][:, :3] @ np.linalg.inv(transform[:3, :3])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        usable = np.isfinite(length) & (length > 1e-30)
        normals = np.where(usable, normalize_rows(n), n)
    faces = arrays["faces"]
    if np.linalg.det(transform[:3, :3]) < 0:
        faces = faces[:, ::-1]  # a mirroring transform flips winding: keep the front side
    uv0 = arrays.get("TEXCOORD_0")
    if uv0 is not None and uv_transform is not None:
        uv0 = (np.column_stack([uv0[:, :2], np.ones(len(uv0))]) @ uv_transform.T)[:, :2]
    uv1 = arrays.get("TEXCOORD_1")
    color = arrays.get("COLOR_0")
    return Mesh(name, positions, faces, normals, material,
                None if uv0 is None else uv0[:, :2], None if uv1 is None else uv1[:, :2],
                color0=None if color is None else color[:, :3])
