"""One reproducible file: the TOML scene file holds materials and meshes with transforms, and a
bake writes the scene file that makes it again (scene.toml, gi.output.recipe)."""

import tomllib

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.core.fileio import read_image
from gi.output.folder import BakeFolder
from gi.scene.file import load_scene

from gi_cli import run_gi
from gltf_builder import GltfBuilder, quad


def test_the_bake_writes_the_scene_file_that_makes_it_again(tmp_path):
    from PIL import Image

    Image.fromarray(np.full((4, 4, 3), 188, np.uint8)).save(tmp_path / "grey.png")
    (tmp_path / "box.toml").write_text(
        'scene = "builtin:cornell"\n'
        '[[materials]]\nname = "red"\nalbedo = [0.7, 0.1, 0.1]\n'
        '[[materials]]\nname = "white"\nalbedo_texture = "grey.png"\n'
        '[[lights]]\ntype = "point"\nposition = [0.28, 0.4, 0.28]\nintensity = 0.05\n'
        '[bake]\ndirections = 16\nresolution = 64\nbounces = 1\n')
    first, second = tmp_path / "first", tmp_path / "second"
    r = run_gi("bake", tmp_path / "box.toml", "-o", first, "--seed", "3", "--light-samples", "8",
               timeout=300)
    assert r.returncode == 0, r.stderr
    written = tomllib.loads((first / "scene.toml").read_text())
    assert written["bake"]["seed"] == 3 and written["bake"]["light_samples"] == 8  # the flags
    assert written["bake"]["directions"] == 16 and written["bake"]["bounces"] == 1
    assert written["materials"][1]["albedo_texture"] == str((tmp_path / "grey.png").resolve())
    # baked again from its own scene file, elsewhere: the same bake
    r = run_gi("bake", first / "scene.toml", "-o", second, "--allow-outside-files", timeout=300)
    assert r.returncode == 0, r.stderr
    a, b = BakeFolder(first), BakeFolder(second)
    assert a.report()["bake_key"] == b.report()["bake_key"]
    np.testing.assert_array_equal(read_image(first / "lightmap.exr"),
                                  read_image(second / "lightmap.exr"))
    # and what the file said took effect: the red wall's albedo, the texture, the point light
    scene = load_scene(tmp_path / "box.toml", allow_outside=True)
    red = next(m for m in scene.materials if m.name == "red")
    white = next(m for m in scene.materials if m.name == "white")
    np.testing.assert_allclose(red.albedo, [0.7, 0.1, 0.1])
    assert np.allclose(white.albedo_texture, 0.50289, atol=2e-3)  # sRGB 188 decoded
    assert [light.kind for light in scene.lights][-1] == "point"


def test_meshes_come_in_with_their_transforms(tmp_path):
    g = GltfBuilder()
    mat = g.material(name="plank", pbrMetallicRoughness={"baseColorFactor": [0.5, 0.4, 0.3, 1]})
    g.node(name="plank", mesh=g.mesh([g.primitive(*quad(1.0), material=mat)]))
    (tmp_path / "plank.gltf").write_text(g.gltf())
    (tmp_path / "room.toml").write_text(
        'scene = "builtin:cornell"\n'
        '[[meshes]]\nfile = "plank.gltf"\ntranslation = [0.3, 0.1, 0.2]\nscale = 0.2\n'
        '[[meshes]]\nfile = "plank.gltf"\nrotation = [90, 0, 0]\nscale = [0.1, 1, 0.1]\n'
        'dynamic = true\n')
    base, scene = load_scene("builtin:cornell"), load_scene(tmp_path / "room.toml")
    added = scene.meshes[len(base.meshes):]
    assert [m.name for m in added] == ["plank", "plank"] and scene.source is None
    lo, hi = added[0].positions.min(axis=0), added[0].positions.max(axis=0)
    np.testing.assert_allclose(lo, [0.2, 0.1, 0.1], atol=1e-12)  # 0.2 m square at the offset
    np.testing.assert_allclose(hi, [0.4, 0.1, 0.3], atol=1e-12)
    np.testing.assert_allclose(added[0].normals, [[0, 1, 0]] * 4, atol=1e-12)
    # rotated 90 degrees about X: the +Y face now faces +Z
    np.testing.assert_allclose(added[1].normals, [[0, 0, 1]] * 4, atol=1e-12)
    assert added[1].dynamic and not added[0].dynamic
    assert scene.materials[added[0].material].name == "plank"
    assert scene.recipe["meshes"][0]["file"] == str((tmp_path / "plank.gltf").resolve())


@pytest.mark.parametrize("text, words", [
    ('scene = "builtin:cornell"\n[[materials]]\nname = "rde"\nalbedo = [1, 0, 0]\n',
     "did you mean 'red'"),
    ('scene = "builtin:cornell"\n[[materials]]\nname = "red"\nalbedo_textur = "x.png"\n',
     "materials[1].albedo_textur"),
    ('scene = "builtin:cornell"\n[[materials]]\nname = "red"\nalbedo_texture = "no.png"\n',
     "not an image"),
    ('[[meshes]]\nfile = "missing.glb"\n', "no such file"),
    ('[[meshes]]\nfile = "../outside.glb"\n', "outside"),
    ('[[meshes]]\nfile = "plank.gltf"\nscale = 0\n', "scale must not be zero"),
    ('[[meshes]]\nfile = "plank.gltf"\ndynamic = 1\n', "dynamic must be true or false"),
    ('[environment]\nconstant = [1, 1, 1]\n', "say which scene"),
])
def test_bad_materials_and_meshes_are_one_line(tmp_path, text, words):
    g = GltfBuilder()
    g.node(name="plank", mesh=g.mesh([g.primitive(*quad(1.0))]))
    (tmp_path / "plank.gltf").write_text(g.gltf())
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(GiError, match=words.replace("[", r"\[").replace("]", r"\]")
                       .replace(".", r"\.")):
        load_scene(path)
