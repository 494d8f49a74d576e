"""The real-file corpus of tests/data/corpus (tests/data/corpus/make_corpus.py; CC0): each
file bakes, its geometry held to assimp's reading of the same file where assimp reads it, and
its baked.glb valid; or it is refused in one line that names the fault."""

import json
from pathlib import Path

import numpy as np
import pytest

from gi.core.errors import GiError
from gi.core.fileio import read_image
from gi.scene.file import load_scene
from gi.scene.glb import split_glb
from gi.scene.gltf_file import GltfFile

from gi_cli import run_gi_all
from validator import validate_all

pytestmark = pytest.mark.xdist_group("corpus")  # one worker: the module's bakes are made once

CORPUS = Path(__file__).resolve().parents[1] / "data" / "corpus"
MANIFEST = json.loads((CORPUS / "manifest.json").read_text())
BAKES = sorted(n for n, e in MANIFEST.items() if e.get("bakes"))
READS = sorted(n for n, e in MANIFEST.items() if e.get("reads"))
REFUSED = sorted(n for n, e in MANIFEST.items() if "refused" in e)
TWINS = sorted(n for n, e in MANIFEST.items() if "twin" in e)


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """Every bakeable file baked at once (the children mostly wait on start-up)."""
    root = tmp_path_factory.mktemp("corpus")
    runs = run_gi_all([["bake", CORPUS / n, "-o", root / n, "--resolution", "32",
                        "--directions", "8", "--bounces", "1", "--no-preview"] for n in BAKES],
                      timeout=600)
    return root, dict(zip(BAKES, runs))


@pytest.fixture(scope="module")
def validated(baked):
    """The Khronos validator's report of every baked.glb."""
    root, _ = baked
    return {Path(path).parent.name: issues for path, issues in
            validate_all([root / n / "baked.glb" for n in BAKES]).items()}


@pytest.mark.parametrize("name", REFUSED)
def test_a_broken_file_is_refused_in_one_line(name):
    # the reader's one-line GiError is what the CLI prints after "gi-bake: error: " (exit 1;
    # tests/cli holds the CLI to that for every GiError)
    with pytest.raises(GiError) as err:
        load_scene(CORPUS / name)
    text = str(err.value)
    assert "\n" not in text and name in text and MANIFEST[name]["refused"] in text, text
    assert "Error" not in text  # no Python exception's name in the message


@pytest.mark.parametrize("name", BAKES)
def test_a_real_file_bakes_into_a_valid_glb(baked, validated, name):
    root, runs = baked
    assert runs[name].returncode == 0, runs[name].stderr
    lightmap = read_image(root / name / "lightmap.exr")
    assert np.isfinite(lightmap).all() and lightmap.max() > 0  # each file has its sun
    issues = validated[name]
    assert issues["numErrors"] == 0, issues["messages"][:5]
    # gi writes every mesh again, so it writes the tangents a normal map needs (MikkTSpace's
    # construction) rather than leave them to each viewer
    assert "MESH_PRIMITIVE_GENERATED_TANGENT_SPACE" not in {m["code"] for m in issues["messages"]}


def _triangles(scene) -> np.ndarray:
    return np.concatenate([m.positions[m.faces] for m in scene.meshes])


@pytest.mark.parametrize("name", READS)
def test_the_geometry_is_what_the_file_holds(name):
    scene = load_scene(CORPUS / name)
    expect = MANIFEST[name]
    assert scene.triangle_count == expect["triangles"]
    if "reference" not in expect:
        return  # assimp reads no Draco, no quantized positions (NaN), no mixed primitive modes
    assimp = pytest.importorskip("assimp_py")
    ref = assimp.import_file(str(CORPUS / expect["reference"]), assimp.Process_Triangulate
                             | assimp.Process_PreTransformVertices)
    tris = np.concatenate([np.asarray(m.vertices, float).reshape(-1, 3)[
        np.asarray(m.indices).reshape(-1, 3)] for m in ref.meshes])
    ours = _triangles(scene)
    assert len(tris) == len(ours)

    def area(t):
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)

    # the same surface in the same place: total area, and the sorted corner points (float32
    # files: 1e-6 relative)
    assert area(ours).sum() == pytest.approx(area(tris).sum(), rel=1e-6)
    np.testing.assert_allclose(np.sort(ours.reshape(-1, 3), axis=0),
                               np.sort(tris.reshape(-1, 3), axis=0), atol=1e-5)


def _primitive_triangles(path: Path) -> list[np.ndarray]:
    """Each primitive's triangles as rows of its corners' attribute values (as the file's
    accessors hold them, sorted by name), the corner that sorts first leading and the winding
    kept: the triangles whatever their vertex numbering and rotation."""
    gltf = GltfFile(*split_glb(path.read_bytes()), path.parent, False)
    out = []
    for mesh in gltf.tree["meshes"]:
        for prim in mesh["primitives"]:
            values = np.concatenate([gltf.accessor(a) for _, a in
                                     sorted(prim["attributes"].items())], axis=1)
            faces = gltf.accessor(prim["indices"])[:, 0].astype(int).reshape(-1, 3)
            turns = np.stack([np.roll(values[faces], -r, axis=1) for r in range(3)], axis=1)
            first = [min(range(3), key=lambda r: tuple(t[r].ravel())) for t in turns]
            rows = turns[np.arange(len(turns)), first].reshape(len(turns), -1)
            out.append(rows[np.lexsort(rows.T[::-1])])
    return out


@pytest.mark.parametrize("name", TWINS)
def test_a_meshopt_file_decodes_to_its_uncompressed_twin(name):
    # meshoptimizer's packer wrote both from one source with one quantization, one of them
    # EXT_meshopt_compression'ed. The codec keeps every value but the packer orders vertices
    # for it and its triangle codes may rotate a triangle's corners: so the same triangles
    # (winding kept) with the same values, exactly
    compressed = _primitive_triangles(CORPUS / name)
    twin = _primitive_triangles(CORPUS / MANIFEST[name]["twin"])
    assert len(compressed) == len(twin)
    for a, b in zip(compressed, twin):
        np.testing.assert_array_equal(a, b)
