"""Scene loading: glTF (hand-written, with KHR_lights_punctual), OBJ + MTL, PLY, bad files."""

import math

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.scene.builtin import builtin_names, load_builtin
from gi.scene.file import load_scene

from gltf_builder import GltfBuilder, quad


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_loads(name):
    scene = load_builtin(f"builtin:{name}")
    assert scene.meshes and scene.triangle_count > 0
    for m in scene.meshes:
        assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0)
        assert m.faces.max() < len(m.positions)


def test_builtin_sizes_and_parameters():
    cornell = load_builtin("builtin:cornell")
    assert cornell.triangle_count == 32
    assert sum(m.emits for m in cornell.materials) == 1
    room = load_builtin("builtin:room")
    static = sum(m.triangle_count for m in room.static_meshes)
    assert 4500 <= static <= 6000  # "about 5,000" (the paper's apartment: 5,186)
    assert [m.triangle_count for m in room.dynamic_meshes] == [2496]  # the paper's vase
    assert room.lights[0].kind == "directional"
    s = load_builtin("builtin:sphere-interior?albedo=0.9&emission=2")
    assert np.allclose(s.materials[0].albedo, 0.9) and np.allclose(s.materials[0].emission, 2)
    # the integrating sphere faces inwards: every normal points at the centre
    m = s.meshes[0]
    assert np.all(np.einsum("ij,ij->i", m.normals, m.positions) < 0)
    with pytest.raises(GiError, match="no parameter 'rho'"):
        load_builtin("builtin:furnace?rho=1")
    with pytest.raises(GiError, match="unknown built-in"):
        load_builtin("builtin:teapot")
    with pytest.raises(GiError, match="is not a float"):
        load_builtin("builtin:furnace?albedo=grey")


def _lit_gltf():
    """Two nodes (one mesh of two primitives, transformed), three punctual lights."""
    g = GltfBuilder()
    pos, faces, normals, uv = quad(2.0)
    red = g.material(name="red", pbrMetallicRoughness={"baseColorFactor": [0.8, 0.1, 0.1, 1]})
    lamp = g.material(name="lamp", emissiveFactor=[1.0, 0.5, 0.25], doubleSided=True,
                      extensions={"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}})
    uv1 = [[0.1, 0.1], [0.4, 0.1], [0.4, 0.4], [0.1, 0.4]]
    mesh = g.mesh([g.primitive(pos, faces, normals, uv, uv1, material=red),
                   g.primitive(np.array(pos) + [0, 1, 0], faces, normals, material=lamp)],
                  name="floor and lamp")
    # rotate 90 degrees about X (y -> z), translate, scale 2 in x
    c = math.cos(math.pi / 4)
    g.node(name="floor", mesh=mesh, translation=[1, 2, 3], rotation=[c, 0, 0, c],
           scale=[2, 1, 1])
    g.tree["extensionsUsed"] = ["KHR_lights_punctual", "KHR_materials_emissive_strength"]
    g.tree["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "directional", "intensity": 1000.0, "color": [1, 0.9, 0.8]},
        {"type": "point", "intensity": 50.0},
        {"type": "spot", "intensity": 20.0, "spot": {"innerConeAngle": 0.2,
                                                     "outerConeAngle": 0.6}},
    ]}}
    # sun pointing straight down: rotate -90 degrees about X takes -Z to -Y
    g.node(name="sun", rotation=[-c, 0, 0, c], extensions={"KHR_lights_punctual": {"light": 0}})
    parent = g.node(name="rig", translation=[0, 10, 0], children=[])
    child = g.node(root=False, name="bulb", translation=[1, 0, 0],
                   extensions={"KHR_lights_punctual": {"light": 1}})
    g.tree["nodes"][parent]["children"].append(child)
    g.node(name="spot", translation=[0, 3, 0], extensions={"KHR_lights_punctual": {"light": 2}})
    return g


@pytest.mark.parametrize("container", ["gltf", "glb"])
def test_handwritten_gltf_with_lights(tmp_path, container):
    g = _lit_gltf()
    path = tmp_path / f"scene.{container}"
    if container == "gltf":
        path.write_text(g.gltf())
    else:
        path.write_bytes(g.glb())
    scene = load_scene(path)
    assert len(scene.meshes) == 2 and {m.name for m in scene.meshes} == {"floor"}
    floor = next(m for m in scene.meshes if scene.materials[m.material].name == "red")
    lamp = next(m for m in scene.meshes if scene.materials[m.material].name == "lamp")
    # node transform: x scaled by 2, then y -> z, then translated by (1, 2, 3)
    assert np.allclose(floor.positions[:, 2], 3.0)  # the plane y = 0 is now z = 3
    assert np.allclose(sorted(set(np.round(floor.positions[:, 0], 6))), [-1.0, 3.0])
    assert np.allclose(floor.normals, [0, 0, 1], atol=1e-6)  # +Y turned to +Z
    assert np.allclose(lamp.positions[:, 2], 4.0)
    # materials: base colour, emissive factor x KHR_materials_emissive_strength
    mats = {m.name: m for m in scene.materials}
    assert np.allclose(mats["red"].albedo, [0.8, 0.1, 0.1])
    assert np.allclose(mats["lamp"].emission, [4.0, 2.0, 1.0]) and mats["lamp"].double_sided
    # the second UV set comes through untouched
    assert floor.uv1 is not None and np.allclose(floor.uv1.min(axis=0), [0.1, 0.1])
    # lights in KHR_lights_punctual units: lux for directional, candela for point and spot
    lights = {l.name: l for l in scene.lights}
    sun = lights["sun"]
    assert sun.kind == "directional" and sun.intensity == 1000.0
    assert sun.angular_diameter == np.radians(0.53)  # no extras.angular_diameter: the sun's
    assert np.allclose(sun.direction, [0, -1, 0], atol=1e-9)
    assert np.allclose(sun.color, [1, 0.9, 0.8])
    bulb = lights["bulb"]
    assert bulb.kind == "point" and bulb.intensity == 50.0
    assert np.allclose(bulb.position, [1, 10, 0])  # the parent's transform applies
    spot = lights["spot"]
    assert spot.inner_cone == 0.2 and spot.outer_cone == 0.6
    assert np.allclose(spot.direction, [0, 0, -1])


def test_a_gltf_suns_disc_from_its_extras(tmp_path):
    g = _lit_gltf()
    specs = g.tree["extensions"]["KHR_lights_punctual"]["lights"]
    for value, words in ((0.02, None), (0.0, None), ("wide", "must be a number"),
                         (0.5, "angular diameter")):
        specs[0]["extras"] = {"angular_diameter": value}
        (tmp_path / "sun.gltf").write_text(g.gltf())
        if words is None:
            sun = next(l for l in load_scene(tmp_path / "sun.gltf").lights if l.name == "sun")
            assert sun.angular_diameter == value
        else:
            with pytest.raises(GiError, match=words):
                load_scene(tmp_path / "sun.gltf")


def test_points_and_lines_are_ignored_with_a_warning(tmp_path):
    g = GltfBuilder()
    pos, faces, normals, _ = quad()
    g.node(mesh=g.mesh([g.primitive(pos, faces, normals),
                        g.primitive(pos, None, mode=0)]))  # mode 0: POINTS
    path = tmp_path / "mixed.gltf"
    path.write_text(g.gltf())
    scene = load_scene(path)
    assert len(scene.meshes) == 1
    assert any("points or lines" in w for w in scene.warnings)


def test_missing_texture_warns_and_uses_the_factor(tmp_path):
    g = GltfBuilder()
    pos, faces, normals, uv = quad()
    g.tree["images"] = [{"uri": "nowhere.png"}]
    g.tree["textures"] = [{"source": 0}]
    mat = g.material(name="tex", pbrMetallicRoughness={"baseColorFactor": [0.5, 0.5, 0.5, 1],
                                                       "baseColorTexture": {"index": 0}})
    g.node(mesh=g.mesh([g.primitive(pos, faces, normals, uv, material=mat)]))
    path = tmp_path / "tex.gltf"
    path.write_text(g.gltf())
    scene = load_scene(path)
    assert scene.materials[0].albedo_texture is None
    assert any("baseColorTexture could not be loaded" in w for w in scene.warnings)


def test_nan_and_degenerate_triangles_are_dropped_with_a_warning(tmp_path):
    g = GltfBuilder()
    pos = [[0, 0, 0], [1, 0, 0], [0, 0, 1], [np.nan, 0, 0], [2, 0, 0]]
    faces = [[0, 2, 1], [0, 3, 1], [1, 1, 4]]
    g.node(mesh=g.mesh([g.primitive(pos, faces)]))
    path = tmp_path / "bad.gltf"
    path.write_text(g.gltf())
    scene = load_scene(path)
    assert scene.meshes[0].triangle_count == 1
    assert any("NaN" in w for w in scene.warnings)
    assert np.all(np.isfinite(scene.meshes[0].normals))


def test_flipped_normals_are_reported(tmp_path):
    g = GltfBuilder()
    pos, faces, normals, _ = quad()
    g.node(mesh=g.mesh([g.primitive(pos, faces, -np.array(normals, float))]))
    path = tmp_path / "flipped.gltf"
    path.write_text(g.gltf())
    scene = load_scene(path)
    assert any("against" in w for w in scene.warnings)


def test_obj_with_mtl(tmp_path):
    (tmp_path / "box.mtl").write_text(
        "newmtl wall\nKd 0.7 0.6 0.5\nnewmtl lamp\nKd 0.8 0.8 0.8\nKe 5 4 3\n"
        "newmtl mirror\nKd 0 0 0\nKs 1 1 1\n")
    (tmp_path / "box.obj").write_text(
        "mtllib box.mtl\nv 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nv 0 1 0\nv 1 1 0\n"
        "usemtl wall\nf 1 3 2\nf 1 4 3\nusemtl lamp\nf 1 2 6\nf 1 6 5\n"
        "usemtl mirror\nf 4 5 6\n")
    scene = load_scene(tmp_path / "box.obj")
    mats = {m.name: m for m in scene.materials}
    assert np.allclose(mats["wall"].albedo, [0.7, 0.6, 0.5])
    assert np.allclose(mats["lamp"].emission, [5, 4, 3])
    assert np.allclose(mats["mirror"].albedo, 0)
    assert any("no diffuse part" in w and "mirror" in w for w in scene.warnings)
    assert scene.triangle_count == 5


def test_ply(tmp_path):
    import trimesh

    path = tmp_path / "box.ply"
    trimesh.creation.box().export(path)
    scene = load_scene(path)
    assert scene.triangle_count == 12 and any("PLY" in w for w in scene.warnings)


@pytest.mark.parametrize("name,content,words", [
    ("missing.glb", None, "no such file"),
    ("scene.fbx", b"x", "unsupported scene type"),
    ("garbage.glb", b"glTF\x02\x00\x00\x00" + b"\xff" * 40, "truncated"),
    ("garbage2.glb", b"glTF\x02\x00\x00\x00\x30\x00\x00\x00" + b"\xff" * 40, "garbage2.glb"),
    ("garbage.gltf", b"{not json", "not glTF JSON"),
    ("empty.obj", b"# nothing\n", "no triangles"),
])
def test_bad_files_are_one_line(tmp_path, name, content, words):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(GiError) as err:
        load_scene(path)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_truncated_glb(tmp_path):
    data = _lit_gltf().glb()
    path = tmp_path / "cut.glb"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(GiError, match="truncated"):
        load_scene(path)


def test_obj_with_tabs_bom_and_relative_indices(tmp_path):
    """Public datasets write `v<TAB>x y z` and negative (relative) face indices. A UTF-8 BOM
    must not hide the first line (here the mtllib, whose Ke makes the square an emitter)."""
    (tmp_path / "m.mtl").write_text("newmtl lamp\nKd\t0.5 0.5 0.5\nKe\t2 3 4\n")
    text = ("mtllib m.mtl\nv\t0 0 0\nv\t1 0 0\nv\t1 0 1\nv\t0 0 1\nusemtl lamp\n"
            "f\t-4 -1 -2\nf -4 -2 -3\n")
    path = tmp_path / "tabs.obj"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    scene = load_scene(path)
    (mesh,) = scene.meshes
    assert mesh.triangle_count == 2
    # no vn and no smoothing group: flat, a vertex per corner (as Blender shades it)
    np.testing.assert_allclose(np.unique(mesh.positions.round(6), axis=0),
                               [(0, 0, 0), (0, 0, 1), (1, 0, 0), (1, 0, 1)])
    assert np.allclose(scene.materials[mesh.material].emission, [2, 3, 4])


@pytest.mark.parametrize("ref", ["/etc/passwd", "../outside.mtl", "file:///etc/passwd"])
def test_obj_material_libraries_stay_in_the_scene_folder(tmp_path, ref):
    (tmp_path / "outside.mtl").write_text("newmtl a\nKd 1 0 0\n")
    inner = tmp_path / "scene"
    inner.mkdir()
    pos, faces, _, _ = quad()
    path = inner / "q.obj"
    path.write_text(f"mtllib {ref}\n" + "".join(f"v {x} {y} {z}\n" for x, y, z in pos)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    with pytest.raises(GiError, match="leaves the scene's folder"):
        load_scene(path)
    if ref == "../outside.mtl":
        assert load_scene(path, allow_outside=True).meshes


def test_the_gltf_default_material_only_where_a_primitive_has_none(tmp_path):
    g = GltfBuilder()
    pos, faces, normals, uv = quad()
    mat = g.material(name="tiles", pbrMetallicRoughness={"baseColorFactor": [0.5, 0.5, 0.5, 1]})
    g.node(name="floor", mesh=g.mesh([g.primitive(pos, faces, normals, uv, material=mat)]))
    path = tmp_path / "one.gltf"
    path.write_text(g.gltf())
    assert [m.name for m in load_scene(path).materials] == ["tiles"]
    g.node(name="bare", mesh=g.mesh([g.primitive(pos, faces, normals, uv)]))
    path.write_text(g.gltf())
    assert [m.name for m in load_scene(path).materials] == ["tiles", "default"]


def test_a_gltf_camera_and_a_scene_file_camera_frame_the_preview(tmp_path):
    g = GltfBuilder()
    pos, faces, normals, uv = quad()
    g.node(name="floor", mesh=g.mesh([g.primitive(pos, faces, normals, uv)]))
    g.tree["cameras"] = [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}}]
    c = math.cos(math.pi / 8)  # turned -45 degrees about X: looking down and ahead (-Z)
    g.node(name="cam", translation=[0, 2, 3], rotation=[-math.sin(math.pi / 8), 0, 0, c],
           camera=0)
    path = tmp_path / "cam.gltf"
    path.write_text(g.gltf())
    eye, target = load_scene(path).view()
    np.testing.assert_allclose(eye, [0, 2, 3], atol=1e-9)
    np.testing.assert_allclose(target - eye, [0, -math.sqrt(0.5), -math.sqrt(0.5)], atol=1e-9)
    toml = tmp_path / "s.toml"
    toml.write_text('scene = "cam.gltf"\n[camera]\neye = [1, 1, 1]\ntarget = [0, 0, 0]\n')
    eye, target = load_scene(toml).view()
    assert eye.tolist() == [1, 1, 1] and target.tolist() == [0, 0, 0]
