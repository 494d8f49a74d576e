"""--sky and --sun: a scene file's [environment] and [sun] in flag form, on a model without
lights, held to the closed forms of an open floor (E = pi L under a constant sky of radiance L;
E = E_sun sin(elevation) under a sun), and written into the bake's scene.toml."""

import tomllib

import numpy as np
import pytest

from gi.core.fileio import read_image

from gi_cli import run_gi, run_gi_all
from gltf_builder import GltfBuilder

BAKE = ["--resolution", "16", "--directions", "16", "--bounces", "1", "--no-preview", "--quiet"]
F32 = 4 * np.finfo(np.float32).eps  # the closed forms are met to float32 rounding


@pytest.fixture(scope="module")
def floor(tmp_path_factory):
    """A 2 m floor facing up with no light of its own, as a downloaded model comes, and a
    scene file that gives it a sun overhead."""
    root = tmp_path_factory.mktemp("floor")
    g = GltfBuilder()
    s = 1.0
    g.node(name="floor", mesh=g.mesh([g.primitive(
        [[-s, 0, -s], [s, 0, -s], [s, 0, s], [-s, 0, s]], [[0, 2, 1], [0, 3, 2]],
        [[0, 1, 0]] * 4)], "floor"))
    (root / "floor.gltf").write_text(g.gltf())
    (root / "noon.toml").write_text('scene = "floor.gltf"\n[sun]\nelevation = 90\n'
                                    'irradiance = 1000\n')
    return root


def _irradiance(folder) -> np.ndarray:
    e = read_image(folder / "lightmap.exr")
    return e[e[..., 0] > 0]  # the floor's texels (the atlas's gutters are black)


def test_sky_and_sun_light_an_unlit_model_as_their_closed_forms(floor, tmp_path):
    unlit, sky, sun, both, replaced = run_gi_all([
        ["bake", floor / "floor.gltf", *BAKE, "-o", tmp_path / "unlit"],
        ["bake", floor / "floor.gltf", *BAKE, "-o", tmp_path / "sky", "--sky", "1,1,1"],
        ["bake", floor / "floor.gltf", *BAKE, "-o", tmp_path / "sun", "--sun", "30,0,100"],
        ["bake", floor / "floor.gltf", *BAKE, "-o", tmp_path / "both", "--sky", "0.5,1,2",
         "--sun", "30,45,100"],
        ["bake", floor / "noon.toml", *BAKE, "-o", tmp_path / "replaced", "--sun", "30,0,100"],
    ])
    assert unlit.returncode == 1 and "--sun" in unlit.stderr and "--sky" in unlit.stderr
    for run in (sky, sun, both, replaced):
        assert run.returncode == 0, run.stderr
    np.testing.assert_allclose(_irradiance(tmp_path / "sky"), np.pi, rtol=F32)
    np.testing.assert_allclose(_irradiance(tmp_path / "sun"), 100 * np.sin(np.radians(30)),
                               rtol=F32)
    e = _irradiance(tmp_path / "both")
    np.testing.assert_allclose(e, np.broadcast_to(50 + np.pi * np.array([0.5, 1, 2]), e.shape),
                               rtol=F32)
    # the flag's sun stands in for the scene file's (1000 lx overhead), not beside it
    np.testing.assert_allclose(_irradiance(tmp_path / "replaced"), 50.0, rtol=F32)


def test_the_flags_go_into_the_recipe_which_bakes_the_same(floor, tmp_path):
    first = run_gi("bake", floor / "floor.gltf", *BAKE, "-o", tmp_path / "a", "--sky",
                   "gradient", "--sun", "40,120,5000,1.5")
    assert first.returncode == 0, first.stderr
    recipe = tomllib.loads((tmp_path / "a" / "scene.toml").read_text())
    assert recipe["sun"] == {"elevation": 40.0, "azimuth": 120.0, "irradiance": 5000.0,
                             "angular_diameter": 1.5}
    assert set(recipe["environment"]) == {"zenith", "horizon", "ground"}
    again = run_gi("bake", tmp_path / "a" / "scene.toml", "--allow-outside-files",
                   "--no-preview", "--quiet", "-o", tmp_path / "b")
    assert again.returncode == 0, again.stderr
    np.testing.assert_array_equal(read_image(tmp_path / "a" / "lightmap.exr"),
                                  read_image(tmp_path / "b" / "lightmap.exr"))


BAD_FLAGS = [
    (["--sun", "95,0,100"], "an elevation in -90..90"),
    (["--sun", "30,0"], "ELEVATION,AZIMUTH,LUX"),
    (["--sun", "30,0,-5"], "lux >= 0"),
    (["--sun", "30,0,5,21"], "a disc of 0..20 degrees"),
    (["--sky", "1,nan,1"], "an .hdr/.exr file that exists, R,G,B or gradient"),
    (["--sky", "1,-1,1"], "numbers >= 0"),
    (["--sky", "missing.hdr"], "an .hdr/.exr file that exists"),
]


def test_a_bad_flag_is_one_line(floor):
    runs = run_gi_all([["plan", floor / "floor.gltf", *flags] for flags, _ in BAD_FLAGS])
    for (flags, says), run in zip(BAD_FLAGS, runs):
        assert run.returncode == 1 and says in run.stderr, (flags, run.stderr)
        assert len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr
