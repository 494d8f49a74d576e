"""One validation layer (gi.scene.validate): every number a bake multiplies is finite and in
range where the scene comes in, so no NaN, Inf or negative value can reach an output. Each
class of bad input from real files and hostile ones gets one clear line, through the library
and through the CLI (exit 1, nothing written)."""

import math

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.core.fileio import write_exr
from gi.scene.file import load_scene

from gi_cli import run_gi
from gltf_builder import GltfBuilder, quad

NAN, INF = float("nan"), float("inf")


def _gltf(tmp_path, material=None, light=None, node=None) -> str:
    g = GltfBuilder()
    pos, faces, normals, uv = quad(2.0)
    mat = g.material(**(material or {"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]}}))
    g.node(name="floor", mesh=g.mesh([g.primitive(pos, faces, normals, uv, material=mat)]))
    g.tree["extensionsUsed"] = ["KHR_lights_punctual"]
    g.tree["extensions"] = {"KHR_lights_punctual": {"lights": [
        light or {"type": "point", "intensity": 10.0}]}}
    g.node(name="lamp", translation=[0, 1, 0], extensions={"KHR_lights_punctual": {"light": 0}},
           **(node or {}))
    path = tmp_path / "scene.gltf"
    # json.dumps writes NaN/Infinity, which Python's glTF readers accept: a hostile file can too
    path.write_text(g.gltf())
    return str(path)


GLTF_CASES = {
    "NaN light colour": ({}, {"type": "point", "color": [NAN, 1, 1]}, {}, "colour must be finite"),
    "infinite intensity": ({}, {"type": "point", "intensity": INF}, {}, "intensity must be finite"),
    "negative intensity": ({}, {"type": "point", "intensity": -5.0}, {}, "outside 0"),
    "zero-scale spot node": ({}, {"type": "spot"}, {"scale": [0, 0, 0]}, "no direction"),
    "NaN base colour": ({"pbrMetallicRoughness": {"baseColorFactor": [NAN, 1, 1, 1]}}, None, {},
                        "base colour (albedo) must be finite"),
    "albedo above 1": ({"pbrMetallicRoughness": {"baseColorFactor": [1.2, 1, 1, 1]}}, None, {},
                       "outside 0..1"),
    "emission 1e30": ({"emissiveFactor": [1, 1, 1], "extensions": {
        "KHR_materials_emissive_strength": {"emissiveStrength": 1e30}}}, None, {},
        "emission (radiance)"),
    "infinite emission": ({"emissiveFactor": [INF, 0, 0]}, None, {}, "must be finite"),
    "spot cones crossed": ({}, {"type": "spot", "spot": {"innerConeAngle": 0.6,
                                                         "outerConeAngle": 0.4}}, {}, "inner cone"),
}


@pytest.mark.parametrize("case", sorted(GLTF_CASES))
def test_bad_numbers_in_gltf_are_refused(tmp_path, case):
    material, light, node, words = GLTF_CASES[case]
    with pytest.raises(GiError, match=words.replace("(", r"\(").replace(")", r"\)")) as err:
        load_scene(_gltf(tmp_path, material, light, node))
    assert "\n" not in str(err.value)


def test_bad_numbers_in_obj_and_toml_are_refused(tmp_path):
    pos, faces, _, _ = quad()
    obj = tmp_path / "q.obj"
    (tmp_path / "q.mtl").write_text("newmtl m\nKd nan 0.5 0.5\n")
    obj.write_text("mtllib q.mtl\nusemtl m\n" + "".join(f"v {x} {y} {z}\n" for x, y, z in pos)
                   + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    with pytest.raises(GiError, match="base colour"):
        load_scene(obj)
    toml = tmp_path / "s.toml"
    toml.write_text('scene = "builtin:cornell"\n[sun]\nelevation = 30\nazimuth = nan\n')
    with pytest.raises(GiError, match="sun.azimuth"):
        load_scene(toml)
    toml.write_text('scene = "builtin:cornell"\n[environment]\nconstant = [1, 1, 1]\n'
                    'intensity = 1e300\n')
    with pytest.raises(GiError, match="environment intensity"):
        load_scene(toml)
    with pytest.raises(GiError, match="albedo"):
        load_scene("builtin:sphere-interior?albedo=1.5")


@pytest.mark.parametrize("peak,intensity", [(np.finfo(np.float32).max, 1.0), (1e9, 1e6)])
def test_an_environment_map_too_bright_is_refused_where_it_is_read(rt, tmp_path, peak,
                                                                    intensity):
    """FLT_MAX texels, or bright ones times a huge intensity: refused where the map is read
    (for the kernels or `gi-bake sh`), once, not by reading it again at load."""
    from gi.bake import BakeSettings, bake
    from gi.envmap.load import load_envmap

    write_exr(tmp_path / "max.exr", np.full((8, 16, 3), peak, np.float32))
    toml = tmp_path / "s.toml"
    toml.write_text(f'scene = "builtin:cornell"\n[environment]\nmap = "max.exr"\n'
                    f'intensity = {intensity}\n')
    scene = load_scene(toml)
    with pytest.raises(GiError, match="brightest texel is"):
        bake(rt, scene, BakeSettings(resolution=32, directions=4, bounces=0))
    if intensity == 1.0:
        with pytest.raises(GiError, match="brightest texel is"):
            load_envmap(tmp_path / "max.exr")


def test_the_cli_refuses_with_one_line_and_writes_nothing(tmp_path):
    scene = _gltf(tmp_path, light={"type": "point", "intensity": math.inf})
    out = tmp_path / "out"
    r = run_gi("bake", scene, "-o", out, "--resolution", 32, "--directions", 4, "--quiet")
    assert r.returncode == 1, r.stderr
    assert r.stderr.count("\n") == 1 and "intensity must be finite" in r.stderr
    assert not out.exists()


def test_an_image_is_read_by_what_it_holds_not_its_name(tmp_path):
    """An 8-bit PNG renamed .hdr must not be baked as linear HDR."""
    from PIL import Image

    from gi.envmap.load import load_envmap

    path = tmp_path / "sky.hdr"
    Image.fromarray(np.full((8, 16, 3), 200, np.uint8)).save(path, format="PNG")
    with pytest.raises(GiError, match="not an OpenEXR or Radiance HDR file inside"):
        load_envmap(path)


def test_absurd_scenes_are_refused_before_they_load(tmp_path):
    """100,000 instances of one mesh: refused from the node graph, before trimesh walks it."""
    g = GltfBuilder()
    pos, faces, normals, uv = quad()
    mesh = g.mesh([g.primitive(pos, faces, normals, uv)])
    for k in range(100_000):
        g.node(mesh=mesh, translation=[k * 2.0, 0, 0])
    path = tmp_path / "many.gltf"
    path.write_text(g.gltf())
    with pytest.raises(GiError, match="100,000 mesh instances"):
        load_scene(path)


def test_outputs_at_a_file_are_one_line(tmp_path):
    (tmp_path / "file").write_text("x")
    r = run_gi("sweep", "builtin:plane-sky", "--resolution", 16, "--vary", "directions=4,8",
               "-o", tmp_path / "file", "--quiet")
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "cannot write" in r.stderr, \
        r.stderr
