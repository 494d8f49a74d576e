"""OBJ + MTL read as the format says (gi.scene.obj), held to assimp's reader of the same files
(assimp-py, a test extra: skipped where it is not installed) and to what the files say."""

from pathlib import Path

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.scene.io import load_scene_file
from gi.scene.obj import logical_lines, read_obj

DATA = Path(__file__).resolve().parents[1] / "data" / "obj"
FILES = ["cornell-relative.obj", "features.obj"]


def _by_material(names: list[str], tris: list[np.ndarray]) -> dict[str, dict]:
    """Per material: its triangles' total area, area-weighted normal and corner positions (a
    triangulation's diagonal may differ between readers; these do not)."""
    out: dict[str, dict] = {}
    for name, t in zip(names, tris):
        cross = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        entry = out.setdefault(name, {"area": 0.0, "normal": np.zeros(3), "points": set()})
        entry["area"] += 0.5 * float(np.linalg.norm(cross, axis=1).sum())
        entry["normal"] += 0.5 * cross.sum(axis=0)
        entry["points"] |= {tuple(np.round(p, 6)) for p in t.reshape(-1, 3)}
    return out


@pytest.mark.parametrize("name", FILES)
def test_the_geometry_is_assimps(name, tmp_path):
    assimp = pytest.importorskip("assimp_py")
    # assimp reads the same file less two things it does not take: a mesh of lines (assimp-py
    # refuses one; gi ignores them) and an mtllib of several files (one statement each)
    for p in DATA.iterdir():
        text = p.read_bytes()
        if p.suffix == ".obj":
            lines = []
            for line in text.split(b"\n"):
                if line.startswith(b"mtllib "):
                    lines += [b"mtllib " + name for name in line.split()[1:]]
                elif not line.startswith(b"l "):
                    lines.append(line)
            text = b"\n".join(lines)
        (tmp_path / p.name).write_bytes(text)
    ref = assimp.import_file(str(tmp_path / name), assimp.Process_Triangulate)
    names, tris = [], []
    for m in ref.meshes:
        faces = np.asarray(m.indices).reshape(-1, 3)
        if not len(faces):
            continue
        names.append(ref.materials[m.material_index]["NAME"])
        tris.append(np.asarray(m.vertices, float).reshape(-1, 3)[faces])
    want = _by_material(names, tris)
    scene = read_obj(DATA / name)
    got = _by_material([scene.materials[m.material].name for m in scene.meshes],
                       [m.positions[m.faces] for m in scene.meshes])
    assert set(got) == set(want)
    for mat in want:
        assert got[mat]["points"] == want[mat]["points"], mat
        assert got[mat]["area"] == pytest.approx(want[mat]["area"], rel=1e-6), mat
        np.testing.assert_allclose(got[mat]["normal"], want[mat]["normal"], atol=1e-6)
    kd = {m["NAME"]: np.asarray(m["COLOR_DIFFUSE"][:3]) for m in ref.materials}
    ke = {m["NAME"]: np.asarray(m["COLOR_EMISSIVE"][:3]) for m in ref.materials}
    for m in scene.materials:
        np.testing.assert_allclose(m.albedo, kd[m.name], rtol=1e-6)
        np.testing.assert_allclose(m.emission, ke[m.name], rtol=1e-6)


def test_relative_indices_count_back_from_their_own_line():
    # the case trimesh got wrong: every face written `f -4 -3 -2 -1` after its own four
    # vertices; resolved against the file's total count they all land on the light's
    scene = read_obj(DATA / "cornell-relative.obj")
    assert sum(m.triangle_count for m in scene.meshes) == 22  # 5 quads + the block's 5, x 2
    by_name = {scene.materials[m.material].name: m for m in scene.meshes}
    light = by_name["light"].positions
    assert np.allclose(light[:, 1], 0.5478) and len(np.unique(light, axis=0)) == 4
    floor = by_name["white"].positions[by_name["white"].faces][:2]
    assert np.allclose(floor[..., 1], 0.0)  # the first white quad is the floor
    red = by_name["red"].positions[:, 0]
    assert red.min() >= 0.5496 and red.max() <= 0.556  # the red wall's own four
    np.testing.assert_allclose(scene.materials[3].emission, [17, 12, 4])


def test_what_the_features_file_says():
    scene = read_obj(DATA / "features.obj")
    meshes = {m.name: m for m in scene.meshes}
    assert set(meshes) == {"ground", "pentagon", "dome/lamp", "dome/checker"}
    assert meshes["pentagon"].triangle_count == 3  # fanned, across the continued line
    ground = meshes["ground"]
    assert np.allclose(ground.normals, [0, 1, 0])
    # vt (0, 0) of the corner at (-2, 0, -2), in glTF's convention (v down)
    corner = np.nonzero(np.all(np.isclose(ground.positions, [-2, 0, -2]), axis=1))[0][0]
    assert np.allclose(ground.uv0[corner], [0.0, 1.0])
    # vertex colours are sRGB: 0.5 -> 0.214 linear
    assert np.allclose(ground.color0[corner], 0.21404114, atol=1e-6)
    checker = next(m for m in scene.materials if m.name == "checker")
    assert checker.albedo_texture is not None and checker.albedo_texture.shape == (4, 4, 3)
    lamp = next(m for m in scene.materials if m.name == "lamp")  # from the second library
    assert np.allclose(lamp.emission, 4.0)
    # the dome's first face has its normals; its second is flat outside the smoothing group
    dome = meshes["dome/lamp"]
    p = dome.positions[dome.faces[1]]
    flat = np.cross(p[1] - p[0], p[2] - p[0])
    assert np.allclose(dome.normals[dome.faces[1]], flat / np.linalg.norm(flat))
    glass = next(m for m in scene.materials if m.name == "glass")
    assert glass.alpha_mode == "BLEND" and glass.alpha == pytest.approx(0.4)
    assert any("line and point" in w for w in scene.warnings)


@pytest.mark.parametrize("text,fault", [
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "line 4 (f): vertex index 0"),
    ("f -1 -2 -3\nv 0 0 0\n", "line 1 (f): vertex index -1 reaches before the first"),
    ("v 0 0\n", "line 1 (v): 3 numbers expected, 2 given"),
    ("v 0 0 x\n", "line 1 (v): not a number"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/2/3/4 2 3\n", "is not v, v/vt, v//vn or v/vt/vn"),
    ("v 0 0 0\nv 1 0 0\nf 1 2\n", "a face needs 3 corners"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "names vertex 9 of 3"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/1 3/1\n", "names texture coordinate 1 of 0"),
])
def test_a_broken_obj_is_one_line_naming_the_fault(tmp_path, text, fault):
    path = tmp_path / "broken.obj"
    path.write_text(text)
    with pytest.raises(GiError) as err:
        load_scene_file(path)
    message = str(err.value)
    assert fault in message and message.startswith(str(path)) and "\n" not in message


def test_statements_continue_past_a_backslash_and_comments_end_them():
    text = "v 1 2 \\\n  3 # a comment\n\n# only a comment\nf 1 \\\n 2 3\nmap_Kd a#b.png\n"
    assert [(n, s.split()) for n, s in logical_lines(text)] == [(1, ["v", "1", "2", "3"]),
                                                              (5, ["f", "1", "2", "3"]),
                                                              (7, ["map_Kd", "a#b.png"])]


def test_vertex_colours_multiply_the_base_colour_in_the_atlas(rt, tmp_path):
    from gi.bake.pipeline import atlas_stage
    from gi.bake.settings import BakeSettings

    (tmp_path / "c.mtl").write_text("newmtl m\nKd 0.5 0.5 0.5\n")
    # sRGB 0.5 on the left edge, 1 on the right: linear 0.214 and 1, interpolated across
    (tmp_path / "c.obj").write_text(
        "mtllib c.mtl\nusemtl m\nv 0 0 0 0.5 0.5 0.5\nv 1 0 0 1 1 1\nv 1 0 -1 1 1 1\n"
        "v 0 0 -1 0.5 0.5 0.5\nf 1 2 3 4\n")
    scene = load_scene_file(tmp_path / "c.obj")
    atlas, _, _ = atlas_stage(rt, scene, BakeSettings(resolution=32), None)
    x = atlas.position[atlas.mask][:, 0]
    want = 0.5 * (0.21404114 + (1 - 0.21404114) * x)  # barycentric: linear along x
    np.testing.assert_allclose(atlas.albedo[atlas.mask][:, 0], want, atol=1e-5)
