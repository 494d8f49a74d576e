"""Bad input (hypothesis): truncated and corrupted scene, TOML and image files get one clear
GiError line, never another exception, a hang or a NaN."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gi.core.errors import GiError

from gi_cli import run_gi_all
from gltf_builder import GltfBuilder, quad

FUZZ = settings(max_examples=100, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


def _valid_files(folder):
    from gi.core.fileio import write_exr
    from gi.envmap.layout import Layout, texels_to_image
    from gi.envmap.load import sky

    g = GltfBuilder()
    pos, faces, normals, uv = quad()
    g.node(mesh=g.mesh([g.primitive(pos, faces, normals, uv, uv)]))
    files = {"scene.glb": g.glb(), "scene.gltf": g.gltf().encode(),
             "scene.obj": b"v 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 3 2\n",
             "scene.toml": b'scene = "builtin:cornell"\n[bake]\ndirections = 8\n'}
    layout = Layout("equirect", 8)
    image = texels_to_image(sky(layout).texels, layout)
    write_exr(folder / "env.exr", image)
    files["env.exr"] = (folder / "env.exr").read_bytes()
    import OpenImageIO as oiio

    out = oiio.ImageOutput.create(str(folder / "env.hdr"))
    out.open(str(folder / "env.hdr"), oiio.ImageSpec(16, 8, 3, oiio.FLOAT))
    out.write_image(np.ascontiguousarray(image, np.float32))
    out.close()
    files["env.hdr"] = (folder / "env.hdr").read_bytes()
    return files


def _mutate(data: bytes, cut: int, flips: list[tuple[int, int]]) -> bytes:
    out = bytearray(data[: max(1, len(data) * cut // 100)])
    for where, value in flips:
        if out:
            out[where % len(out)] = value
    return bytes(out)


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    return _valid_files(tmp_path_factory.mktemp("valid"))


@pytest.mark.parametrize("name", ["scene.glb", "scene.gltf", "scene.obj", "scene.toml",
                                  "env.exr", "env.hdr"])
@FUZZ
@given(cut=st.integers(1, 100),
       flips=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=8))
def test_corrupted_files_give_one_line(valid, tmp_path, name, cut, flips):
    from gi.envmap.load import load_envmap
    from gi.scene.file import load_scene

    path = tmp_path / name
    path.write_bytes(_mutate(valid[name], cut, flips))
    try:
        if name.startswith("env."):
            env = load_envmap(path)
            assert np.all(np.isfinite(env.texels))
        else:
            scene = load_scene(path)
            for m in scene.meshes:
                assert np.all(np.isfinite(m.positions)) and np.all(np.isfinite(m.normals))
    except GiError as err:
        assert "\n" not in str(err) and str(err)


@pytest.mark.parametrize("name", ["scene.glb", "scene.gltf", "scene.obj", "scene.toml",
                                  "env.exr", "env.hdr"])
def test_corrupted_files_through_the_cli_end_in_time(valid, tmp_path, name):
    """The same mutations as a user meets them: `gi-bake info` / `gi-bake sh` in a child
    process, each within a minute (a hang fails), exit 0 or 1 with one line, never 70."""
    rng = np.random.default_rng(7)
    args = []
    for k in range(6):
        path = tmp_path / f"{k}-{name}"
        flips = [(int(rng.integers(0, 10**6)), int(rng.integers(0, 256))) for _ in range(4)]
        path.write_bytes(_mutate(valid[name], int(rng.integers(1, 101)), flips))
        args.append(["sh", path, "--json"] if name.startswith("env.") else ["info", path])
    for a, r in zip(args, run_gi_all(args, timeout=60)):
        assert r.returncode in (0, 1), (a, r.returncode, r.stderr)
        if r.returncode == 1:
            assert r.stderr.strip().count("\n") == 0 and "error" in r.stderr, (a, r.stderr)
