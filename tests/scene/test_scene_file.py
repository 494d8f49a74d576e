"""TOML scene files: what glTF cannot say, and their errors."""

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.scene.file import load_scene


def _write(tmp_path, text, name="scene.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_full_scene_file(tmp_path):
    path = _write(tmp_path, """
scene = "builtin:room"
[environment]
constant = [0.5, 0.6, 0.7]
intensity = 2.0
[sun]
elevation = 90
irradiance = 1000
[probes]
positions = [[1, 1, 1], [2, 1, 2]]
[dynamic]
meshes = ["table"]
[bake]
texel_density = 25
bounces = "auto"
directions = 128
""")
    scene = load_scene(path)
    assert scene.environment.kind == "constant" and scene.environment.intensity == 2.0
    sun = scene.lights[-1]
    assert sun.intensity == 1000 and np.allclose(sun.direction, [0, -1, 0], atol=1e-12)
    assert sun.angular_diameter == np.radians(0.53)  # the real sun's, unless the file says
    assert scene.probes.shape == (2, 3)
    assert {m.name for m in scene.dynamic_meshes} == {"table", "vase"}
    assert scene.settings == {"texel_density": 25, "bounces": "auto", "directions": 128}


def test_environment_map_relative_to_the_file(tmp_path):
    from gi.core.fileio import write_exr

    write_exr(tmp_path / "sky.exr", np.ones((8, 16, 3), np.float32))
    scene = load_scene(_write(tmp_path, 'scene = "builtin:furnace"\n[environment]\nmap = "sky.exr"\n'))
    assert scene.environment.kind == "map"
    assert scene.environment.map_path == str(tmp_path / "sky.exr")


@pytest.mark.parametrize("text,words", [
    ("scene = ", "not valid TOML"),
    ("[bake]\ndirections = 3\n", "say which scene"),
    ('scene = "builtin:cornell"\ncolour = 1\n', "unknown key 'colour'"),
    ('scene = "builtin:cornell"\n[bake]\nsamples = 3\n', "unknown key bake.samples"),
    ('scene = "builtin:cornell"\n[sun]\nirradance = 5\nelevation = 30\n',
     "did you mean 'irradiance'"),
    ('scene = "builtin:cornell"\nbake = 3\n', "bake must be a table"),
    ('scene = "builtin:cornell"\ndynamic = 1\n', "dynamic must be a table"),
    ('scene = "builtin:cornell"\nenvironment = "sky.hdr"\n', "environment must be a table"),
    ('scene = "builtin:cornell"\n[dynamic]\nmeshes = 3\n', "list of mesh names"),
    ('scene = "builtin:cornell"\n[sun]\nelevation = 30\nazimuth = "north"\n',
     "sun.azimuth must be a number"),
    ('scene = "builtin:cornell"\n[sun]\nelevation = 30\ncolor = [1, 1]\n', "three numbers"),
    ('scene = "builtin:cornell"\n[bake]\natlas = "bogus"\n', "shared"),
    ('scene = "builtin:cornell"\n[bake]\nlmax = 9\n', "did you mean 'env_lmax'"),
    ('scene = "builtin:cornell"\n[bake]\nleak_guard = 1\n', "bake.leak_guard must be a bool"),
    ('scene = "builtin:cornell"\n[probes]\npositions = [[1, 2]]\n', "[x, y, z]"),
    ('scene = "builtin:cornell"\n[probes]\npositions = [[1, 2, nan]]\n', "finite"),
    ('scene = "scene.toml"\n', "loop (scene.toml -> scene.toml)"),
    ('scene = "/etc/passwd.glb"\n', "leaves the scene's folder"),
    ('scene = "../x.glb"\n', "leaves the scene's folder"),
    ('scene = "builtin:cornell"\n[environment]\nmap = "/etc/passwd"\n',
     "leaves the scene's folder"),
    ('scene = "builtin:cornell"\n[bake]\nbounces = 1.5\n', "bounces"),
    ('scene = "builtin:cornell"\n[dynamic]\nmeshes = ["teapot"]\n', "'teapot' is not in the scene"),
    ('scene = "builtin:cornell"\n[environment]\nmap = "none.hdr"\n', "does not exist"),
    ('scene = "builtin:cornell"\n[sun]\nirradiance = 5\n', "direction"),
    ('scene = "builtin:cornell"\n[sun]\ndirection = [0, 0, 0]\n', "must not be zero"),
    ('scene = "builtin:cornell"\n[sun]\nelevation = 30\nangular_diameter = 25\n',
     "at most 20 (the sun's is 0.53)"),
    ('scene = "builtin:cornell"\n[sun]\nelevation = 30\nangular_diameter = -1\n',
     "at least 0"),
    ('scene = "builtin:cornell"\n[[lights]]\ntype = "point"\nposition = [0, 1, 0]\n'
     'angular_diameter = 1\n', "is for a directional light"),
    ('scene = "builtin:cornell"\n[environment]\nconstant = [1, 2]\n', "three numbers"),
    ('scene = "missing.glb"\n', "no such file"),
])
def test_scene_file_errors_are_one_line(tmp_path, text, words):
    with pytest.raises(GiError) as err:
        load_scene(_write(tmp_path, text))
    assert words in str(err.value) and "\n" not in str(err.value)


def test_lights_in_the_scene_file(tmp_path):
    scene = load_scene(_write(tmp_path, 'scene = "builtin:plane-sky?light=sky"\n'
                              '[[lights]]\ntype = "spot"\nposition = [0, 2, 0]\n'
                              'direction = [0, -1, 0]\nintensity = 80\ninner_cone = 10\n'
                              'outer_cone = 30\n[[lights]]\ntype = "point"\n'
                              'position = [1, 1, 1]\ncolor = [1, 0.5, 0.25]\n'))
    spot, point = scene.lights[-2:]
    assert spot.kind == "spot" and spot.intensity == 80
    assert np.isclose(spot.outer_cone, np.radians(30)) and np.allclose(spot.direction, [0, -1, 0])
    assert point.kind == "point" and np.allclose(point.color, [1, 0.5, 0.25])
    for text, words in (('[[lights]]\ntype = "area"\n', "type must be"),
                        ('[[lights]]\ntype = "point"\n', "needs position"),
                        ('[[lights]]\ntype = "point"\nposition = [0, 1, 0]\nintesity = 3\n',
                         "did you mean 'intensity'"),
                        ('[[lights]]\ntype = "spot"\nposition = [0, 1, 0]\ninner_cone = 50\n'
                         'outer_cone = 40\n', "inner cone")):
        with pytest.raises(GiError, match=words):
            load_scene(_write(tmp_path, 'scene = "builtin:cornell"\n' + text))


def test_a_suns_disc_in_degrees(tmp_path):
    scene = load_scene(_write(tmp_path, 'scene = "builtin:cornell"\n[sun]\nelevation = 40\n'
                              'angular_diameter = 2\n[[lights]]\ntype = "directional"\n'
                              'angular_diameter = 0\n'))
    sun, hard = scene.lights[-2:]
    assert sun.angular_diameter == np.radians(2) and hard.angular_diameter == 0
