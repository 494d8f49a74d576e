"""Scene files in: glTF 2.0 (.gltf/.glb) and PLY through trimesh, OBJ + MTL through gi's own
reader (gi.scene.obj: trimesh's got relative indices wrong).

trimesh decodes buffers, accessors, images and the node graph. What it drops is read from the
file itself: the second UV set (TEXCOORD_1, the lightmap UVs), `KHR_lights_punctual` and
`KHR_materials_emissive_strength`. To tie trimesh's objects back to the glTF they came from, the JSON is rewritten
before trimesh sees it: every node, material and primitive gets a name that carries its index,
each primitive becomes its own mesh, and TEXCOORD_1 is renamed `_TEXCOORD_1` (trimesh keeps
attributes that start with `_`).
"""

from __future__ import annotations

import io
import json
import re
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from gi.core.color import srgb_decode
from gi.core.errors import GiError
from gi.core.fileio import referenced_path
from gi.core.limits import MAX_INSTANCES
from gi.scene.glb import join_glb, split_glb
from gi.scene.model import GltfSource, Light, Material, Mesh, Scene, clean_mesh, normalize_rows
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
            scene = _load_gltf(path, allow_outside)
        elif suffix == ".obj":
            scene = read_obj(path, allow_outside)
        else:
            scene = _load_ply(path)
    except GiError as err:
        raise GiError(f"{path}: {err}") from None
    except Exception as err:  # trimesh and the decoders raise many kinds on broken files
        text = str(err).strip().splitlines()
        raise GiError(f"{path}: cannot read {suffix[1:]} ({type(err).__name__}"
                      f"{': ' + text[0] if text else ''})") from None
    if not scene.meshes:
        raise GiError(f"{path}: the scene has no triangles to bake")
    return scene


# --- glTF ---------------------------------------------------------------------------------

def _tag_gltf(tree: dict) -> dict:
    """Rewrite the glTF JSON so trimesh's names say which node/primitive/material they are."""
    tree = json.loads(json.dumps(tree))  # deep copy
    nodes = tree.setdefault("nodes", [])
    old_meshes = tree.get("meshes", [])
    new_meshes, first_of = [], []
    for m, mesh in enumerate(old_meshes):
        first_of.append(len(new_meshes))
        for p, prim in enumerate(mesh.get("primitives", [])):
            attrs = prim.get("attributes", {})
            if "TEXCOORD_1" in attrs:
                attrs["_TEXCOORD_1"] = attrs.pop("TEXCOORD_1")
            new_meshes.append({"name": f"gi-prim-{m}-{p}", "primitives": [prim]})
    tree["meshes"] = new_meshes
    for i in range(len(nodes)):
        node = nodes[i]
        node["name"] = f"gi-node-{i}"
        if "mesh" in node:
            m = node.pop("mesh")
            count = len(old_meshes[m].get("primitives", []))
            children = node.setdefault("children", [])
            for p in range(count):
                children.append(len(nodes))
                nodes.append({"name": f"gi-node-{i}-p{p}", "mesh": first_of[m] + p})
    for i, mat in enumerate(tree.get("materials", [])):
        mat["name"] = f"gi-mat-{i}"
    return tree


def _check_instances(tree: dict) -> None:
    """Refuse a node graph that instances more meshes than gi handles, before trimesh walks
    it (a 100,000-instance file took minutes there)."""
    nodes = tree.get("nodes", []) if isinstance(tree, dict) else []
    count = sum(1 for n in nodes if isinstance(n, dict) and "mesh" in n)
    if count > MAX_INSTANCES:
        raise GiError(f"{count:,} mesh instances: gi loads at most {MAX_INSTANCES:,} (merge "
                      "them into fewer meshes)")


def gltf_uri_path(folder: Path, uri: str, allow_outside: bool, what: str = "uri") -> Path:
    """The file a glTF URI names (percent-decoded, relative to the glTF), by the rule of every
    file a scene names: in its folder unless allowed (gi.core.fileio.referenced_path)."""
    return referenced_path(folder, unquote(uri), what, allow_outside)


def _check_uris(tree: dict, folder: Path, allow_outside: bool) -> None:
    """A glTF's buffers and images by URI, checked before trimesh's resolver reads any path."""
    for key in ("buffers", "images"):
        items = tree.get(key, []) if isinstance(tree, dict) else []
        for item in items if isinstance(items, list) else []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:"):
                gltf_uri_path(folder, uri, allow_outside, f"{key[:-1]} uri")


def srgb_to_linear(image) -> np.ndarray:
    """(H, W, 3) linear float32 from an 8-bit sRGB PIL image (glTF colour textures are sRGB)."""
    return srgb_decode(np.asarray(image.convert("RGB"), np.float32) / 255.0)


def _gltf_material(index: int, spec: dict, decoded, warnings: list[str]) -> Material:
    pbr = spec.get("pbrMetallicRoughness", {})
    name = spec.get("name") or f"material {index}"
    albedo = np.asarray(pbr.get("baseColorFactor", [1, 1, 1, 1])[:3], float)
    strength = spec.get("extensions", {}).get("KHR_materials_emissive_strength", {}).get(
        "emissiveStrength", 1.0)
    emission = np.asarray(spec.get("emissiveFactor", [0, 0, 0]), float) * float(strength)
    textures = {}
    for key, attr in (("baseColorTexture", "baseColorTexture"),
                      ("emissiveTexture", "emissiveTexture")):
        wanted = key in pbr or key in spec
        image = getattr(decoded, attr, None) if decoded is not None else None
        if wanted and image is None:
            warnings.append(f"material {name!r}: its {key} could not be loaded: using the factor")
        textures[key] = srgb_to_linear(image) if image is not None else None
    if spec.get("extensions", {}).get("KHR_materials_pbrSpecularGlossiness") and not pbr:
        warnings.append(f"material {name!r}: specular-glossiness only: base colour taken as 1")
    return Material(name, albedo, emission, textures["baseColorTexture"],
                    textures["emissiveTexture"], bool(spec.get("doubleSided", False)))


def _load_gltf(path: Path, allow_outside: bool) -> Scene:
    import trimesh

    raw = path.read_bytes()
    if path.suffix.lower() == ".glb":
        tree, binary = split_glb(raw)
        _check_instances(tree)
        _check_uris(tree, path.parent, allow_outside)
        tagged = _tag_gltf(tree)
        tm = trimesh.load(io.BytesIO(join_glb(tagged, binary)), file_type="glb",
                          force="scene", merge_primitives=False)
    else:
        tree, binary = json.loads(raw.decode("utf-8")), None
        _check_instances(tree)
        _check_uris(tree, path.parent, allow_outside)
        tagged = _tag_gltf(tree)
        tm = trimesh.load(io.BytesIO(json.dumps(tagged).encode()), file_type="gltf",
                          force="scene", merge_primitives=False,
                          resolver=trimesh.resolvers.FilePathResolver(str(path)))
    warnings: list[str] = []
    nodes = tree.get("nodes", [])
    node_names = [n.get("name") or f"node {i}" for i, n in enumerate(nodes)]

    # materials: the JSON's numbers, trimesh's decoded images (found by the tag in the name)
    decoded: dict[int, object] = {}
    for geom in tm.geometry.values():
        mat = getattr(getattr(geom, "visual", None), "material", None)
        match = re.fullmatch(r"gi-mat-(\d+)", getattr(mat, "name", "") or "")
        if match:
            decoded[int(match.group(1))] = mat
    specs = tree.get("materials", [])
    materials = [_gltf_material(i, s, decoded.get(i), warnings) for i, s in enumerate(specs)]
    default_material = len(materials)
    materials.append(Material("default", np.full(3, 1.0), np.zeros(3)))  # the glTF default

    meshes: list[Mesh] = []
    skipped_other = 0
    for node_name in tm.graph.nodes_geometry:
        transform, geom_name = tm.graph[node_name]
        geom = tm.geometry[geom_name]
        match = re.fullmatch(r"gi-prim-(\d+)-(\d+)", geom_name)
        node_match = re.fullmatch(r"gi-node-(\d+)-p\d+", node_name)
        if not hasattr(geom, "faces") or match is None:
            skipped_other += 1
            continue
        m, p = int(match.group(1)), int(match.group(2))
        prim = tree["meshes"][m]["primitives"][p]
        owner = node_names[int(node_match.group(1))] if node_match else node_name
        mesh = _world_mesh(geom, np.asarray(transform, float), owner,
                           prim.get("material", default_material),
                           "NORMAL" in prim.get("attributes", {}))
        if node_match:  # the node it hangs from; gi's own baked.glb marks dynamic meshes
            mesh.node = int(node_match.group(1))
            extras = nodes[mesh.node].get("extras")
            mark = extras.get("gi") if isinstance(extras, dict) else None
            mesh.dynamic = isinstance(mark, dict) and mark.get("dynamic") is True
        if (mesh := clean_mesh(mesh, warnings)) is not None:
            meshes.append(mesh)
    if skipped_other:
        warnings.append(f"{skipped_other} primitives are points or lines: ignored")

    if all(m.material != default_material for m in meshes):
        materials.pop()  # the glTF default material only where a primitive has none
    lights = _gltf_lights(tree, tm, node_names)
    return Scene(path.stem, meshes, materials, lights, warnings=warnings,
                 camera=_gltf_camera(tree),
                 source=GltfSource(tree, binary, path.parent, allow_outside))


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
              for c in n.get("children", [])}
    transform, k, seen = np.eye(4), index, set()
    while k is not None and k not in seen:
        seen.add(k)
        transform = node_matrix(nodes[k]) @ transform
        k = parent.get(k)
    return transform


def _gltf_camera(tree: dict) -> tuple | None:
    """(eye, target) of the first node with a camera: its origin, looking down its -Z (trimesh
    keeps no graph frame for camera nodes, so the node chain is composed here)."""
    nodes = tree.get("nodes", [])
    for i, node in enumerate(nodes):
        if isinstance(node, dict) and "camera" in node:
            transform = world_matrix(nodes, i)
            eye, forward = transform[:3, 3], transform[:3, :3] @ np.array([0.0, 0.0, -1.0])
            ok = np.all(np.isfinite(forward)) and np.linalg.norm(forward) > 0
            return (eye.copy(), eye + forward / np.linalg.norm(forward)) if ok else None
    return None


def _world_mesh(geom, transform: np.ndarray, name: str, material: int,
                has_normals: bool) -> Mesh:
    v = np.asarray(geom.vertices, float)
    positions = v @ transform[:3, :3].T + transform[:3, 3]
    normals = None  # none given: clean_mesh makes the flat normals glTF asks for
    if has_normals:
        # normals transform by the inverse transpose (non-uniform scale, mirroring)
        normals = normalize_rows(np.asarray(geom.vertex_normals, float)
                                 @ np.linalg.inv(transform[:3, :3]))
    faces = np.asarray(geom.faces, np.int64)
    if np.linalg.det(transform[:3, :3]) < 0:
        faces = faces[:, ::-1]  # a mirroring transform flips winding: keep the front side
    uv0 = getattr(geom.visual, "uv", None)
    uv0 = None if uv0 is None else np.column_stack([uv0[:, 0], 1.0 - uv0[:, 1]])
    uv1 = getattr(geom, "vertex_attributes", {}).get("_TEXCOORD_1")
    uv1 = None if uv1 is None else np.asarray(uv1, float).reshape(-1, 2)
    return Mesh(name, positions, faces, normals, material, uv0, uv1)


def _gltf_lights(tree: dict, tm, node_names: list[str]) -> list[Light]:
    specs = tree.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    lights = []
    for i, node in enumerate(tree.get("nodes", [])):
        ref = node.get("extensions", {}).get("KHR_lights_punctual", {}).get("light")
        if ref is None:
            continue
        if not 0 <= ref < len(specs):
            raise GiError(f"node {node_names[i]!r} refers to light {ref}, which does not exist")
        spec = specs[ref]
        kind = spec.get("type")
        if kind not in ("directional", "point", "spot"):
            raise GiError(f"light {ref} has unknown type {kind!r}")
        transform = np.asarray(tm.graph.get(frame_to=f"gi-node-{i}")[0], float)
        direction = transform[:3, :3] @ np.array([0.0, 0.0, -1.0])
        spot = spec.get("spot", {})
        lights.append(Light(
            kind=kind,
            color=np.asarray(spec.get("color", [1.0, 1.0, 1.0]), float),
            intensity=float(spec.get("intensity", 1.0)),
            position=transform[:3, 3].copy(),
            direction=direction / length if (length := np.linalg.norm(direction)) > 0
            else np.zeros(3),  # zero scale: no direction (gi.scene.validate says so)
            name=spec.get("name") or node_names[i],
            node=i,
            range=spec.get("range"),
            inner_cone=float(spot.get("innerConeAngle", 0.0)),
            outer_cone=float(spot.get("outerConeAngle", np.pi / 4)),
        ))
    return lights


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
