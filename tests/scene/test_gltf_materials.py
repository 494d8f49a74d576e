"""glTF materials as a renderer reads them: metallic (baseColor x (1 - metallic) is what a
surface reflects diffusely), the metallicRoughness texture's blue channel, COLOR_0, and
KHR_texture_transform. Oracles: the glTF specification's rules and closed forms."""

import base64
import io

import numpy as np
import pytest
from PIL import Image

from gi.bake import BakeSettings, bake
from gi.bake.pipeline import atlas_stage
from gi.scene.io import load_scene_file

from gltf_builder import GltfBuilder, quad

SUN = 1000.0  # lux, from straight above
COS = np.cos(np.radians(30))


def _png_uri(rgb: np.ndarray) -> str:
    out = io.BytesIO()
    Image.fromarray(np.asarray(rgb, np.uint8)).save(out, format="PNG")
    return "data:image/png;base64," + base64.b64encode(out.getvalue()).decode()


def _floor_and_wall(wall_material: dict, path):
    """A 4 m floor and, along its -X edge, a 2 m high wall facing +X; a sun 30 degrees from
    the zenith, leaning so that it lights the wall's face and the floor."""
    g = GltfBuilder()
    grey = g.material(name="floor", pbrMetallicRoughness={"baseColorFactor": [0.5] * 3 + [1]})
    wall = g.material(name="wall", **wall_material)
    pos, faces, normals, uv = quad(4.0)
    g.node(name="floor", mesh=g.mesh([g.primitive(pos, faces, normals, uv, material=grey)]))
    wpos = [[-2, 0, -2], [-2, 0, 2], [-2, 2, 2], [-2, 2, -2]]
    g.node(name="wall", mesh=g.mesh([g.primitive(wpos, [[0, 2, 1], [0, 3, 2]], [[1, 0, 0]] * 4,
                                                 [[0, 0], [1, 0], [1, 1], [0, 1]],
                                                 material=wall)]))
    s, c = np.sin(np.radians(30)), COS
    g.tree["extensionsUsed"] = ["KHR_lights_punctual"]
    g.tree["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "directional", "intensity": SUN}]}}
    # the light travels along the node's -Z: turn -Z to (-sin, -cos, 0), down and towards -X
    axis = np.array([0.0, 0.0, -1.0])
    d = np.array([-s, -c, 0.0])
    k = np.cross(axis, d)
    k /= np.linalg.norm(k)
    half = np.arccos(np.dot(axis, d)) / 2
    g.node(name="sun", rotation=[*(k * np.sin(half)).tolist(), float(np.cos(half))],
           extensions={"KHR_lights_punctual": {"light": 0}})
    path.write_text(g.gltf())
    return path


def _floor_e(rt, path):
    r = bake(rt, load_scene_file(path), BakeSettings(resolution=64, directions=64, bounces=2))
    floor = np.abs(r.samples.normal[:, 1] - 1) < 1e-6
    return r.irradiance[floor][:, 0], r.samples.position[floor]


def test_a_metal_wall_sends_no_light_on_to_the_floor(rt, tmp_path):
    metal = {"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 1.0}}
    white = {"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0.0}}
    e_metal, pos = _floor_e(rt, _floor_and_wall(metal, tmp_path / "metal.gltf"))
    e_white, _ = _floor_e(rt, _floor_and_wall(white, tmp_path / "white.gltf"))
    # no sky and a metal wall: the floor's E is the sun's alone, I cos(theta), exactly where
    # the wall does not shade it (the sun leans towards -X, over the wall's top: x > -2 +
    # 2 tan 30 is lit)
    lit = pos[:, 0] > -2 + 2 * np.tan(np.radians(30)) + 0.2
    np.testing.assert_allclose(e_metal[lit], SUN * COS, rtol=1e-5)
    # a white diffuse wall adds to it: everywhere on average, and at every texel near it
    # (x < 0: the wall fills much of what such a texel's rays see)
    assert e_white[lit].mean() > SUN * COS * 1.001
    assert np.all(e_white[lit & (pos[:, 0] < 0)] > SUN * COS * 1.001)


def test_a_metallic_texture_takes_its_share_of_the_diffuse_albedo(rt, tmp_path):
    g = GltfBuilder()
    blue = np.zeros((1, 2, 3), np.uint8)
    blue[0, 1, 2] = 255  # right half metal, left half not
    g.tree["images"] = [{"uri": _png_uri(blue)}]
    g.tree["samplers"] = [{"magFilter": 9728, "minFilter": 9728}]
    g.tree["textures"] = [{"source": 0, "sampler": 0}]
    m = g.material(name="m", pbrMetallicRoughness={
        "baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0.5,
        "metallicRoughnessTexture": {"index": 0}})
    pos, faces, normals, uv = quad(1.0)
    g.node(name="q", mesh=g.mesh([g.primitive(pos, faces, normals, uv, material=m)]))
    path = tmp_path / "m.gltf"
    path.write_text(g.gltf())
    scene = load_scene_file(path)
    atlas, _, _ = atlas_stage(rt, scene, BakeSettings(resolution=32), None)
    albedo = atlas.albedo[atlas.mask][:, 0]
    u = atlas.position[atlas.mask][:, 0] + 0.5  # the quad's u runs with x
    # bilinear between the two texel centres (u = 1/4, 3/4), wrapping at the edges
    t = np.clip((u - 0.25) / 0.5, 0, 1)
    far = (u > 0.3) & (u < 0.7)  # away from the wrap-around blend at the edges
    np.testing.assert_allclose(albedo[far], 0.8 * (1 - 0.5 * t[far]), atol=1e-5)


def test_the_default_metallic_factor_is_one(tmp_path):
    g = GltfBuilder()
    g.tree["materials"].append({"name": "bare", "pbrMetallicRoughness": {
        "baseColorFactor": [0.5, 0.5, 0.5, 1]}})  # no metallicFactor: the spec's 1
    pos, faces, normals, uv = quad(1.0)
    g.node(name="q", mesh=g.mesh([g.primitive(pos, faces, normals, uv, material=0),
                                  g.primitive(pos, faces, normals, uv)]))
    path = tmp_path / "d.gltf"
    path.write_text(g.gltf())
    scene = load_scene_file(path)
    assert [m.metallic for m in scene.materials] == [1.0, 1.0]  # and the default material's
    assert np.all(scene.materials[0].diffuse == 0)


def test_vertex_colours_and_texture_transforms_reach_the_atlas(rt, tmp_path):
    g = GltfBuilder()
    m = g.material(name="c", pbrMetallicRoughness={"baseColorFactor": [1, 1, 1, 1]})
    pos, faces, normals, uv = quad(1.0)
    prim = g.primitive(pos, faces, normals, uv, material=m)
    colour = np.array([[0.2, 0.4, 0.6, 1.0]] * 4, np.float32)  # COLOR_0 is linear
    prim["attributes"]["COLOR_0"] = g.accessor(colour, "VEC4")
    g.node(name="q", mesh=g.mesh([prim]))
    path = tmp_path / "c.gltf"
    path.write_text(g.gltf())
    atlas, _, _ = atlas_stage(rt, load_scene_file(path), BakeSettings(resolution=32), None)
    np.testing.assert_allclose(atlas.albedo[atlas.mask], np.tile([0.2, 0.4, 0.6], (
        int(atlas.mask.sum()), 1)), atol=1e-6)


@pytest.mark.parametrize("offset,scale", [([0.5, 0.0], [1.0, 1.0]), ([0.0, 0.0], [0.5, 1.0])])
def test_khr_texture_transform_moves_the_base_colour_texture(tmp_path, offset, scale):
    g = GltfBuilder()
    g.tree["extensionsUsed"] = ["KHR_texture_transform"]
    g.tree["images"] = [{"uri": _png_uri(np.full((2, 2, 3), 255, np.uint8))}]
    g.tree["textures"] = [{"source": 0}]
    m = g.material(name="t", pbrMetallicRoughness={"baseColorTexture": {
        "index": 0, "extensions": {"KHR_texture_transform": {"offset": offset,
                                                             "scale": scale}}}})
    pos, faces, normals, uv = quad(1.0)
    g.node(name="q", mesh=g.mesh([g.primitive(pos, faces, normals, uv, material=m)]))
    path = tmp_path / "t.gltf"
    path.write_text(g.gltf())
    (mesh,) = load_scene_file(path).meshes
    corner = np.nonzero(np.all(np.isclose(mesh.positions, [0.5, 0, 0.5]), axis=1))[0][0]
    # uv (1, 1) there; the extension's uv' = offset + scale x uv (no rotation)
    np.testing.assert_allclose(mesh.uv0[corner], np.add(offset, scale), atol=1e-12)
