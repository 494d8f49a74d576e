"""baked.glb: valid glTF (the Khronos validator, run with node), the input's hierarchy, names,
materials, textures, lights and dynamic meshes kept, the geometry back in the same world
places, and the RGBM lightmap decoding to lightmap.exr within its quantisation bound."""

import base64
import io
from pathlib import Path

import numpy as np
import pytest

from gi.core.fileio import read_image
from gi.scene.file import load_scene
from gi.scene.glb import split_glb

from gi_cli import run_gi
from glb_lightmap import rgbm_lightmap
from gltf_builder import GltfBuilder
from validator import validate

ROOT = Path(__file__).resolve().parents[2]


def _png(rgb8) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(rgb8, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def _box(size, centre=(0, 0, 0)):
    """A closed axis-aligned box, outward faces, with per-face UVs (24 vertices)."""
    c, h = np.asarray(centre, float), np.asarray(size, float) / 2
    pos, nrm, uv, faces = [], [], [], []
    for axis in range(3):
        for side in (-1.0, 1.0):
            u, v = [a for a in range(3) if a != axis]
            n = np.zeros(3)
            n[axis] = side
            base = len(pos)
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[v] = side * h[axis], du * h[u], dv * h[v]
                pos.append(c + p)
                nrm.append(n)
                uv.append([(du + 1) / 2, (dv + 1) / 2])
            quad = [[base, base + 1, base + 2], [base, base + 2, base + 3]]
            for tri in quad:
                e = np.cross(pos[tri[1]] - pos[tri[0]], pos[tri[2]] - pos[tri[0]])
                faces.append(tri if e @ n > 0 else tri[::-1])
    return np.array(pos), np.array(faces), np.array(nrm), np.array(uv)


def house_glb(path: Path) -> dict:
    """A scene that uses what a real glTF does: a transformed hierarchy, one mesh instanced
    twice and once mirrored, a base-colour texture, a spot light under a parent, a camera, a
    dynamic mesh (gi's node extras), a primitive without a material."""
    g = GltfBuilder()
    s = 1.0
    floor = ([[-s, 0, -s], [s, 0, -s], [s, 0, s], [-s, 0, s]], [[0, 2, 1], [0, 3, 2]],
             [[0, 1, 0]] * 4, [[0, 0], [2, 0], [2, 2], [0, 2]])
    png = _png([[[200, 40, 40], [40, 200, 40]], [[40, 40, 200], [220, 220, 220]]])
    g.tree["images"] = [{"uri": "data:image/png;base64," + base64.b64encode(png).decode(),
                         "name": "checker"}]
    g.tree["samplers"] = [{"wrapS": 10497, "wrapT": 10497}]
    g.tree["textures"] = [{"source": 0, "sampler": 0, "name": "checker"}]
    tiles = g.material(name="tiles", pbrMetallicRoughness={
        "baseColorTexture": {"index": 0}, "metallicFactor": 0.0})
    paint = g.material(name="paint", pbrMetallicRoughness={"baseColorFactor": [0.7, 0.6, 0.5, 1],
                                                           "metallicFactor": 0.0})
    floor_mesh = g.mesh([g.primitive(*floor, material=tiles)], name="floor")
    box = _box((0.3, 0.4, 0.3), (0, 0.2, 0))
    box_mesh = g.mesh([g.primitive(*box, material=paint)], name="crate")
    statue = _box((0.1, 0.5, 0.1), (0, 0.25, 0))
    statue_mesh = g.mesh([g.primitive(*statue, material=paint)], name="statue")
    plain_mesh = g.mesh([g.primitive(*_box((0.2, 0.1, 0.2), (0, 0.05, 0)))], name="plain")
    c = np.cos(np.pi / 4)
    g.tree["extensionsUsed"] = ["KHR_lights_punctual"]
    g.tree["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "spot", "intensity": 40.0, "name": "lamp",
         "spot": {"innerConeAngle": 0.4, "outerConeAngle": 0.9}}]}}
    g.tree["cameras"] = [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}}]
    crates = g.node(root=False, name="crates", rotation=[0, np.sin(0.3), 0, np.cos(0.3)],
                    children=[])
    nodes = g.tree["nodes"]
    a = g.node(root=False, name="crate_a", mesh=box_mesh, translation=[0.4, 0, 0.3])
    b = g.node(root=False, name="crate_b", mesh=box_mesh, translation=[-0.4, 0, 0.2],
               scale=[-1, 1, 1])  # mirrored
    nodes[crates]["children"] = [a, b]
    lamp = g.node(root=False, name="lamp", translation=[0, 1.5, 0], rotation=[-c, 0, 0, c],
                  extensions={"KHR_lights_punctual": {"light": 0}})
    stat = g.node(root=False, name="statue", mesh=statue_mesh, translation=[0.1, 0, -0.5],
                  extras={"gi": {"dynamic": True}})
    plain = g.node(root=False, name="plain", mesh=plain_mesh, translation=[-0.5, 0, -0.5])
    cam = g.node(root=False, name="eye", camera=0, translation=[0, 1.0, 2.5])
    g.node(name="house", translation=[3, 0, -1], scale=[2, 2, 2],
           children=[g.node(root=False, name="ground", mesh=floor_mesh), crates, lamp, stat,
                     plain, cam])
    path.write_bytes(g.glb())
    return {"png": png, "tree": g.tree}


def test_baked_glb_is_valid_and_keeps_the_scene(tmp_path):
    src = tmp_path / "house.glb"
    made = house_glb(src)
    out = tmp_path / "bake"
    r = run_gi("bake", "--no-preview", str(src), "-o", str(out), "--resolution", "96",
               "--directions", "16", "--bounces", "1", timeout=300)
    assert r.returncode == 0, r.stderr
    glb = out / "baked.glb"
    issues = validate(glb)
    assert issues["numErrors"] == 0, issues["messages"][:5]
    assert issues["numWarnings"] == 0, issues["messages"][:5]
    assert validate(out / "baked_unlit.glb")["numErrors"] == 0

    tree, blob = split_glb(glb.read_bytes())
    # the hierarchy and names as they came in
    names = [n.get("name") for n in tree["nodes"]]
    assert names[:len(made["tree"]["nodes"])] == [n["name"] for n in made["tree"]["nodes"]]
    for given, kept in zip(made["tree"]["nodes"], tree["nodes"]):
        assert given.get("children", []) == kept.get("children", [])
        for key in ("translation", "rotation", "scale", "camera", "extensions"):
            assert given.get(key) == kept.get(key), (given["name"], key)
        assert ("mesh" in given) == ("mesh" in kept), given["name"]
    assert tree["scenes"] == made["tree"]["scenes"] and tree["cameras"] == made["tree"]["cameras"]
    assert tree["extensions"]["KHR_lights_punctual"] == made["tree"]["extensions"][
        "KHR_lights_punctual"]
    # the texture's bytes unchanged, in the buffer now
    image = tree["images"][0]
    view = tree["bufferViews"][image["bufferView"]]
    start = view.get("byteOffset", 0)
    assert blob[start:start + view["byteLength"]] == made["png"]
    # static materials name the lightmap on TEXCOORD_1; the dynamic mesh has neither
    mats = {m["name"]: m for m in tree["materials"]}
    assert {"tiles", "paint", "paint (dynamic)"} <= set(mats)
    lm = mats["tiles"]["extensions"]["MSFT_lightmap"]
    assert lm["lightmapTexture"]["texCoord"] == 1 and lm["extras"]["encoding"] == "RGBM"
    assert "MSFT_lightmap" not in mats["paint (dynamic)"].get("extensions", {})
    statue = tree["nodes"][names.index("statue")]
    assert statue["extras"]["gi"]["dynamic"] is True
    prim = tree["meshes"][statue["mesh"]]["primitives"][0]
    assert "TEXCOORD_1" not in prim["attributes"]
    assert tree["materials"][prim["material"]]["name"] == "paint (dynamic)"
    assert tree["extras"]["gi"]["probes"] == "probes.json" and (out / "probes.json").is_file()

    # loaded back: every mesh in the same world place, lightmap UVs on the static ones
    before, after = load_scene(src), load_scene(glb)
    assert sorted(m.name for m in before.meshes) == sorted(m.name for m in after.meshes)
    for name in {m.name for m in before.meshes}:
        def tris(scene):
            return np.concatenate([m.positions[m.faces] for m in scene.meshes if m.name == name])

        def key(t):  # a triangle as its sorted corners (the unwrap re-orders vertices)
            return sorted(map(tuple, np.round(np.sort(t.reshape(-1, 9), axis=1), 4).tolist()))

        assert key(tris(before)) == key(tris(after)), name
        area = [0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
                for t in (tris(before), tris(after))]
        assert np.isclose(area[0].sum(), area[1].sum(), rtol=1e-5), name
    for m in after.meshes:
        assert (m.uv1 is None) == m.dynamic and (m.name == "statue") == m.dynamic
        # the winding faces the same way as the normals (the mirrored crate included)
        p = m.positions[m.faces]
        face_n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        assert np.all(np.einsum("ij,ij->i", face_n, m.normals[m.faces].mean(axis=1)) > 0), m.name
    assert [light.position.round(6).tolist() for light in after.lights] == \
        [light.position.round(6).tolist() for light in before.lights]
    np.testing.assert_allclose(after.camera[0], before.camera[0], atol=1e-9)

    # the RGBM lightmap is lightmap.exr within its 8-bit quantisation
    decoded, bound = rgbm_lightmap(tree, blob, lm)
    exr = read_image(out / "lightmap.exr").astype(np.float64)
    assert np.all(np.abs(decoded - exr) <= bound)
    assert lm["extras"]["range"] == pytest.approx(exr.max(), rel=1e-6)  # nothing clips


def test_lights_of_a_scene_file_become_gltf_lights(tmp_path):
    """A TOML file's sun and [[lights]] are not in the glTF it names: the export adds them as
    KHR_lights_punctual nodes that load back where and as they were."""
    house_glb(tmp_path / "house.glb")
    (tmp_path / "scene.toml").write_text(
        'scene = "house.glb"\n[sun]\ndirection = [0.3, -0.8, 0.5]\nirradiance = 2.0\n'
        'angular_diameter = 1.25\n'
        '[[lights]]\ntype = "spot"\nposition = [3.2, 1.4, -1.1]\ndirection = [0, -1, 0.2]\n'
        'intensity = 5\nouter_cone = 40\n')
    out = tmp_path / "bake"
    r = run_gi("bake", "--no-preview", tmp_path / "scene.toml", "-o", out, "--resolution", "64",
               "--directions", "16", "--bounces", "0", timeout=300)
    assert r.returncode == 0, r.stderr
    assert validate(out / "baked.glb")["numErrors"] == 0
    before, after = load_scene(tmp_path / "scene.toml"), load_scene(out / "baked.glb")
    assert len(after.lights) == len(before.lights) == 3
    for a, b in zip(sorted(before.lights, key=lambda x: x.kind),
                    sorted(after.lights, key=lambda x: x.kind)):
        assert a.kind == b.kind and a.intensity == pytest.approx(b.intensity)
        np.testing.assert_allclose(b.direction, a.direction, atol=1e-9)
        if a.kind == "directional":  # its disc, through extras.angular_diameter
            assert b.angular_diameter == pytest.approx(np.radians(1.25), rel=1e-12)
        else:
            np.testing.assert_allclose(b.position, a.position, atol=1e-9)
            assert b.outer_cone == pytest.approx(a.outer_cone)


def test_an_image_outside_the_scene_folder_is_refused(tmp_path):
    """A glTF's image URI that leaves the scene's folder is refused in one line, as every
    file a scene names; allowed, the image is read and baked.glb carries it."""
    secret = _png([[[1, 2, 3]]])
    (tmp_path / "secret.png").write_bytes(secret)
    (tmp_path / "scene").mkdir()
    g = GltfBuilder()
    g.tree["images"] = [{"uri": "../secret.png"}]
    g.tree["textures"] = [{"source": 0}]
    mat = g.material(name="m", pbrMetallicRoughness={"baseColorTexture": {"index": 0}})
    pos, faces, normals, uv = [[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], \
        [[0, 2, 1], [0, 3, 2]], [[0, 1, 0]] * 4, [[0, 0], [1, 0], [1, 1], [0, 1]]
    g.node(name="floor", mesh=g.mesh([g.primitive(pos, faces, normals, uv, material=mat)]))
    (tmp_path / "scene" / "s.gltf").write_text(g.gltf())
    (tmp_path / "scene" / "s.toml").write_text('scene = "s.gltf"\n[sun]\nelevation = 50\n')
    out = tmp_path / "bake"
    base = ["bake", tmp_path / "scene" / "s.toml", "-o", out, "--resolution", "32",
            "--directions", "4"]
    r = run_gi(*base, timeout=300)
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "leaves the scene's folder" in r.stderr and not out.exists()
    r = run_gi(*base, "--allow-outside-files", timeout=300)
    assert r.returncode == 0, r.stderr
    assert secret in (out / "baked.glb").read_bytes()
    assert validate(out / "baked.glb")["numErrors"] == 0


@pytest.mark.parametrize("name", ["cornell-relative.obj", "features.obj"])
def test_the_obj_corpus_bakes_into_valid_glbs(tmp_path, name):
    """The project-made OBJ files of tests/data/obj (relative indices, objects, smoothing,
    vertex colours, textures, a transparent material): each bakes, and its baked.glb is valid."""
    out = tmp_path / "bake"
    r = run_gi("bake", "--no-preview", str(ROOT / "tests" / "data" / "obj" / name), "-o", str(out),
               "--resolution", "64", "--directions", "8", "--bounces", "1", timeout=300)
    assert r.returncode == 0, r.stderr
    issues = validate(out / "baked.glb")
    assert issues["numErrors"] == 0, issues["messages"][:5]
