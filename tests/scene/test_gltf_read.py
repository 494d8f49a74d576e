"""glTF 2.0 read as the specification says (gi.scene.gltf, gi.scene.gltf_file): primitive
modes, normalized and quantized accessors, sparse accessors, Draco, deep node graphs, and
faults named in one line. Oracles: the specification's own rules, written out by hand here."""

import json

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.scene.io import load_scene_file

from gltf_builder import GltfBuilder

QUAD = np.array([[0, 0, 0], [1, 0, 0], [1, 0, -1], [0, 0, -1]], np.float32)  # faces +y


def _area_normal(mesh) -> tuple[float, np.ndarray]:
    p = mesh.positions[mesh.faces]
    c = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return 0.5 * float(np.linalg.norm(c, axis=1).sum()), c.sum(axis=0)


def _write(tmp_path, g: GltfBuilder, name="s.gltf"):
    path = tmp_path / name
    path.write_text(g.gltf())
    return path


@pytest.mark.parametrize("mode,order,triangles", [
    (4, [0, 1, 2, 0, 2, 3], 2),  # TRIANGLES
    (5, [1, 2, 0, 3], 2),  # STRIP: (1, 2, 0), then (2, 3, 0) reversed to keep the winding
    (6, [0, 1, 2, 3], 2),  # FAN: (0, 1, 2), (0, 2, 3)
])
def test_every_triangle_mode_gives_the_same_quad(tmp_path, mode, order, triangles):
    g = GltfBuilder()
    prim = g.primitive(QUAD, None, mode=mode)
    prim["indices"] = g.accessor(np.asarray(order, np.uint32), "SCALAR")
    g.node(name="q", mesh=g.mesh([prim]))
    (mesh,) = load_scene_file(_write(tmp_path, g)).meshes
    area, normal = _area_normal(mesh)
    assert mesh.triangle_count == triangles and area == pytest.approx(1.0)
    np.testing.assert_allclose(normal / np.linalg.norm(normal), [0, 1, 0], atol=1e-12)


def test_points_and_lines_are_ignored_with_a_warning(tmp_path):
    g = GltfBuilder()
    tri = g.primitive(QUAD[:3], [[0, 1, 2]])
    g.node(name="n", mesh=g.mesh([tri, g.primitive(QUAD, None, mode=1)]))
    scene = load_scene_file(_write(tmp_path, g))
    assert len(scene.meshes) == 1 and any("points or lines" in w for w in scene.warnings)


def test_normalized_and_quantized_accessors_map_as_the_spec_says(tmp_path):
    # KHR_mesh_quantization: int16 positions, normalized, and a node scale bringing them back
    g = GltfBuilder()
    g.tree["extensionsUsed"] = g.tree["extensionsRequired"] = ["KHR_mesh_quantization"]
    q = np.array([[0, 0, 0], [32767, 0, 0], [32767, 0, -32767], [0, 0, -32768]], np.int16)
    offset = len(g.blob)
    g.blob += q.tobytes() + b"\0" * (-q.nbytes % 4)
    g.tree["bufferViews"].append({"buffer": 0, "byteOffset": offset, "byteLength": q.nbytes})
    g.tree["accessors"].append({"bufferView": len(g.tree["bufferViews"]) - 1,
                                "componentType": 5122, "normalized": True, "count": 4,
                                "type": "VEC3"})
    uv = np.array([[0, 0], [65535, 0], [65535, 65535], [0, 65535]], np.uint16)
    offset = len(g.blob)
    g.blob += uv.tobytes()
    g.tree["bufferViews"].append({"buffer": 0, "byteOffset": offset, "byteLength": uv.nbytes})
    g.tree["accessors"].append({"bufferView": len(g.tree["bufferViews"]) - 1,
                                "componentType": 5123, "normalized": True, "count": 4,
                                "type": "VEC2"})
    n = len(g.tree["accessors"])
    prim = {"attributes": {"POSITION": n - 2, "TEXCOORD_0": n - 1},
            "indices": g.accessor(np.array([0, 1, 2, 0, 2, 3], np.uint32), "SCALAR")}
    g.node(name="q", mesh=g.mesh([prim]), scale=[2.0, 2.0, 2.0])
    (mesh,) = load_scene_file(_write(tmp_path, g)).meshes
    # int16 normalized: c / 32767, and -32768 clamps to -1; uint16: c / 65535
    np.testing.assert_allclose(np.unique(mesh.positions, axis=0),
                               [[0, 0, -2], [0, 0, 0], [2, 0, -2], [2, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(np.unique(mesh.uv0, axis=0), [[0, 0], [0, 1], [1, 0], [1, 1]])


def test_a_sparse_accessor_substitutes_its_values(tmp_path):
    # positions with no buffer view (all zeros) and three of four set by a sparse block
    g = GltfBuilder()
    idx = g.accessor(np.array([1, 2, 3], np.uint32), "SCALAR")
    val = g.accessor(QUAD[1:], "VEC3")
    views = [g.tree["accessors"][idx]["bufferView"], g.tree["accessors"][val]["bufferView"]]
    g.tree["accessors"].append({"componentType": 5126, "count": 4, "type": "VEC3", "sparse": {
        "count": 3, "indices": {"bufferView": views[0], "componentType": 5125},
        "values": {"bufferView": views[1]}}})
    prim = {"attributes": {"POSITION": len(g.tree["accessors"]) - 1},
            "indices": g.accessor(np.array([0, 1, 2, 0, 2, 3], np.uint32), "SCALAR")}
    g.node(name="q", mesh=g.mesh([prim]))
    (mesh,) = load_scene_file(_write(tmp_path, g)).meshes
    np.testing.assert_allclose(np.unique(mesh.positions, axis=0), np.unique(QUAD, axis=0))


def test_a_draco_compressed_mesh_decodes_to_its_source(tmp_path):
    import DracoPy

    rng = np.random.default_rng(1)
    pts = rng.random((30, 3))
    faces = np.array([[i, (i + 1) % 30, (i + 7) % 30] for i in range(30)])
    bits = 16
    data = DracoPy.encode(pts, faces, quantization_bits=bits, preserve_order=True)
    g = GltfBuilder()
    offset = len(g.blob)
    g.blob += data + b"\0" * (-len(data) % 4)
    g.tree["bufferViews"].append({"buffer": 0, "byteOffset": offset, "byteLength": len(data)})
    g.tree["accessors"] += [{"componentType": 5126, "count": 30, "type": "VEC3"},
                            {"componentType": 5125, "count": 90, "type": "SCALAR"}]
    g.tree["extensionsUsed"] = g.tree["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    prim = {"attributes": {"POSITION": 0}, "indices": 1, "extensions": {
        "KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}}}
    g.node(name="d", mesh=g.mesh([prim]))
    (mesh,) = load_scene_file(_write(tmp_path, g)).meshes
    # flat-shaded (no normals): a vertex per corner, in the source's face order
    got = mesh.positions[mesh.faces]
    # Draco's quantization: a grid of 2^bits - 1 steps over the largest extent
    step = np.ptp(pts, axis=0).max() / (2 ** bits - 1)
    np.testing.assert_allclose(got, pts[faces], atol=step)


def test_a_chain_of_100000_nodes_is_walked_once_without_recursion(tmp_path):
    g = GltfBuilder()
    prim = g.primitive(QUAD[:3], [[0, 1, 2]])
    n = 100_000
    g.tree["nodes"] = [{"translation": [0.001, 0, 0], "children": [i + 1]} for i in range(n)]
    g.tree["nodes"].append({"name": "leaf", "mesh": g.mesh([prim])})
    g.tree["scenes"][0]["nodes"] = [0]
    (mesh,) = load_scene_file(_write(tmp_path, g)).meshes
    assert mesh.positions[:, 0].min() == pytest.approx(100.0, rel=1e-9)


def test_a_cycle_in_the_node_graph_is_cut(tmp_path):
    g = GltfBuilder()
    prim = g.primitive(QUAD[:3], [[0, 1, 2]])
    g.tree["nodes"] = [{"children": [1]}, {"children": [0], "mesh": g.mesh([prim])}]
    g.tree["scenes"][0]["nodes"] = [0]
    assert len(load_scene_file(_write(tmp_path, g)).meshes) == 1


def _tree_with(**changes) -> dict:
    g = GltfBuilder()
    g.node(name="q", mesh=g.mesh([g.primitive(QUAD, [[0, 1, 2], [0, 2, 3]])]))
    tree = json.loads(g.gltf())
    for path, value in changes.items():
        node = tree
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        node[int(keys[-1]) if keys[-1].isdigit() else keys[-1]] = value
    return tree


@pytest.mark.parametrize("changes,fault", [
    ({"asset__version": "1.0"}, "glTF 1.0: not supported"),
    ({"extensionsRequired": ["KHR_texture_basisu"]},
     "uses KHR_texture_basisu: not supported"),
    ({"accessors__0__type": "VEC7"}, "accessor 0: type 'VEC7' is not one of"),
    ({"accessors__0__componentType": 1}, "accessor 0: componentType 1 is not"),
    ({"accessors__0__count": 400}, "accessor 0: 400 elements need 4800 bytes"),
    ({"accessors__1__byteOffset": 4000}, "accessor 1: 6 elements need 4024 bytes"),
    ({"bufferViews__0__byteStride": 2}, "byteStride 2 is smaller than an element"),
    ({"meshes__0__primitives__0__indices": 9}, "accessor 9 does not exist"),
    ({"meshes__0__primitives__0__material": 3}, "material 3 does not exist"),
    ({"bufferViews__0__byteLength": 10 ** 6}, "bufferView 0 (bytes 0..1000000) lies outside"),
    ({"meshes__0__primitives__0__mode": 9}, "mode 9 is not a glTF primitive mode"),
    ({"nodes__0__translation": [1, 2]}, "node 0: a transform that is not numbers"),
])
def test_a_broken_gltf_is_one_line_naming_the_fault(tmp_path, changes, fault):
    path = tmp_path / "broken.gltf"
    path.write_text(json.dumps(_tree_with(**changes)))
    with pytest.raises(GiError) as err:
        load_scene_file(path)
    message = str(err.value)
    assert fault in message, message
    assert message.startswith(str(path)) and "\n" not in message
    assert "Error" not in message  # no Python exception's name


def test_an_index_past_the_vertices_names_its_accessor(tmp_path):
    g = GltfBuilder()
    g.node(name="q", mesh=g.mesh([g.primitive(QUAD, [[0, 1, 7]])]))
    with pytest.raises(GiError, match=r"mesh 0 primitive 0: indices accessor 1: index 7 past "
                                      r"the 4 vertices"):
        load_scene_file(_write(tmp_path, g))


def test_a_glb_of_glTF_1_is_refused_by_name(tmp_path):
    path = tmp_path / "old.glb"
    path.write_bytes(b"glTF\x01\x00\x00\x00" + (40).to_bytes(4, "little") + b"\0" * 28)
    with pytest.raises(GiError, match="glTF 1.0 binary: not supported"):
        load_scene_file(path)


def test_data_uris_that_are_not_base64_are_one_line(tmp_path):
    tree = _tree_with(buffers__0__uri="data:application/octet-stream;base64,@@@")
    path = tmp_path / "b.gltf"
    path.write_text(json.dumps(tree))
    with pytest.raises(GiError, match="buffer 0: a data uri that is not base64"):
        load_scene_file(path)


def test_zero_normals_are_replaced_and_said_once(tmp_path):
    g = GltfBuilder()
    g.node(name="q", mesh=g.mesh([g.primitive(QUAD, [[0, 1, 2], [0, 2, 3]], [[0, 0, 0]] * 4)]))
    scene = load_scene_file(_write(tmp_path, g))
    (mesh,) = scene.meshes
    # the quad winds to face +y (QUAD's corners run counter-clockwise seen from above)
    np.testing.assert_allclose(mesh.normals, np.tile([0, 1, 0], (4, 1)), atol=1e-12)
    assert sum("normals are zero" in w for w in scene.warnings) == 1
