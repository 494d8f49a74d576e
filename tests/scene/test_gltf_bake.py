"""A hand-written glTF baked end to end: light units as KHR_lights_punctual defines them, and a
base colour texture decoded from sRGB into the atlas's albedo."""

import base64
import io

import numpy as np

from gi.bake import BakeSettings, bake
from gi.bake.samples import ray_offset
from gi.scene.file import load_scene

from gltf_builder import GltfBuilder


def _png(rgb8) -> str:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(rgb8, np.uint8)).save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def test_spot_light_and_texture_from_gltf(rt, tmp_path):
    g = GltfBuilder()
    size = 4.0
    s = size / 2
    pos = [[-s, 0, -s], [s, 0, -s], [s, 0, s], [-s, 0, s]]
    g.tree["images"] = [{"uri": _png(np.full((4, 4, 3), [188, 188, 188]))}]  # sRGB 188 -> 0.5
    g.tree["textures"] = [{"source": 0}]
    mat = g.material(name="tiles", pbrMetallicRoughness={
        "baseColorFactor": [1, 1, 1, 1], "baseColorTexture": {"index": 0}})
    g.node(name="floor", mesh=g.mesh([g.primitive(pos, [[0, 2, 1], [0, 3, 2]], [[0, 1, 0]] * 4,
                                                  [[0, 0], [1, 0], [1, 1], [0, 1]],
                                                  material=mat)]))
    c = np.cos(np.pi / 4)
    g.tree["extensionsUsed"] = ["KHR_lights_punctual"]
    g.tree["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "spot", "intensity": 80.0, "spot": {"innerConeAngle": 0.3,
                                                     "outerConeAngle": 0.5}}]}}
    # pointing straight down from 2 m: rotate -90 degrees about X takes -Z to -Y
    g.node(name="spot", translation=[0, 2, 0], rotation=[-c, 0, 0, c],
           extensions={"KHR_lights_punctual": {"light": 0}})
    path = tmp_path / "spot.gltf"
    path.write_text(g.gltf())
    scene = load_scene(path)
    r = bake(rt, scene, BakeSettings(resolution=96, directions=16, bounces=0))
    # the texture: sRGB 188/255 decodes to 0.5029 linear
    assert np.allclose(r.samples.albedo, 0.50289, atol=2e-3)
    p = r.samples.position.astype(float)
    h = 2.0 - ray_offset(scene, r.samples)
    d2 = h * h + p[:, 0] ** 2 + p[:, 2] ** 2
    cos_axis = h / np.sqrt(d2)  # angle from the spot's axis, which points straight down
    # KHR_lights_punctual: E = I cos(theta) / d^2 x the smooth cone attenuation
    scale = 1 / max(1e-3, np.cos(0.3) - np.cos(0.5))
    att = np.clip(cos_axis * scale - np.cos(0.5) * scale, 0, 1) ** 2
    exact = 80.0 * cos_axis / d2 * att
    assert np.abs(r.irradiance[:, 0] - exact).max() <= 1e-4 * exact.max()
    inside = np.arccos(np.clip(cos_axis, -1, 1)) < 0.29
    outside = np.arccos(np.clip(cos_axis, -1, 1)) > 0.51
    assert inside.any() and outside.any() and np.all(r.irradiance[outside] == 0)


def _inward_cube(g: GltfBuilder, normals: bool) -> None:
    """A closed 2 m cube whose triangles are wound to face its inside, as one primitive."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = []
    for axis in range(3):
        for side in (-1, 1):
            quad = [i for i, c in enumerate(corners) if c[axis] == side]
            a, b, c, d = quad[0], quad[1], quad[3], quad[2]  # around the face
            for tri in ([a, b, c], [a, c, d]):
                p = corners[tri]
                n = np.cross(p[1] - p[0], p[2] - p[0])
                faces.append(tri if n[axis] * side < 0 else tri[::-1])  # inwards
    pos, idx = corners, np.array(faces)
    given = -corners / np.linalg.norm(corners, axis=1, keepdims=True) if normals else None
    g.node(name="box", mesh=g.mesh([g.primitive(pos, idx, given)]))


def test_a_sealed_box_without_normals_stays_dark_under_the_sun(rt, tmp_path):
    """glTF without NORMAL means flat normals (spec 3.7.2.1): the inward-wound faces of a
    closed box face inwards and the sun outside cannot reach them; +Y normals for all would
    light the floor's back and the inside of the lid."""
    g = GltfBuilder()
    _inward_cube(g, normals=False)
    g.tree["extensionsUsed"] = ["KHR_lights_punctual"]
    g.tree["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "directional", "intensity": 50000.0}]}}
    c = np.cos(np.pi / 4)
    g.node(name="sun", rotation=[-c, 0, 0, c], extensions={"KHR_lights_punctual": {"light": 0}})
    path = tmp_path / "box.gltf"
    path.write_text(g.gltf())
    scene = load_scene(path)
    m = scene.meshes[0]
    p = m.positions[m.faces]
    face_n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    face_n /= np.linalg.norm(face_n, axis=1, keepdims=True)
    for k in range(3):
        np.testing.assert_allclose(m.normals[m.faces[:, k]], face_n, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", face_n, -p.mean(axis=1)) > 0)  # all face inwards
    r = bake(rt, scene, BakeSettings(resolution=48, directions=16, bounces=1))
    assert np.all(r.no_bounce == 0) and np.all(r.irradiance == 0)
