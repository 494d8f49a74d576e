"""An atlas of several pages through a whole bake: baked.glb with a lightmap texture a page,
every triangle on its page at the layout's texels, each page the EXR's rows within RGBM's
quantisation, the glTF valid, and the web page's direct-light textures a page."""

import json

import numpy as np
import pytest
from PIL import Image

from gi.core.fileio import read_image
from gi.output.folder import BakeFolder
from gi.scene.glb import split_glb

from gi_cli import run_gi
from glb_lightmap import rgbm_lightmap
from validator import validate

pytestmark = pytest.mark.xdist_group("pages")  # one worker: the module's bakes are made once


def _accessor(tree, blob, index):
    acc = tree["accessors"][index]
    view = tree["bufferViews"][acc["bufferView"]]
    dtype = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[
        acc["componentType"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    return np.frombuffer(blob, dtype, acc["count"] * width, start).reshape(acc["count"], width)


@pytest.fixture(scope="module")
def paged(tmp_path_factory):
    out = tmp_path_factory.mktemp("paged") / "bake"
    # the box's 16 charts cannot share one 16 x 16 page: 4 pages
    r = run_gi("bake", "builtin:cornell", "-o", out, "--resolution", "16", "--directions",
               "16", "--bounces", "1", "--no-preview", timeout=300)
    assert r.returncode == 0, r.stderr
    return out


def test_every_triangle_is_on_its_page_at_the_layouts_texels(paged):
    texels = BakeFolder(paged).texels()
    assert texels.pages > 1 and texels.height == 16 * texels.pages and texels.width == 16
    tree, blob = split_glb((paged / "baked.glb").read_bytes())
    images = tree["images"]
    pages = [m["extensions"]["MSFT_lightmap"] for m in tree["materials"]
             if "MSFT_lightmap" in m.get("extensions", {})]
    assert sorted({p["extras"]["page"] for p in pages}) == list(range(texels.pages))
    assert len({p["lightmapTexture"]["index"] for p in pages}) == texels.pages
    assert sum("gi lightmap page" in i.get("name", "") for i in images) == texels.pages
    # the layout's triangles by their corners (builtin meshes sit in world space: new roots)
    where = {}
    for t, tri in enumerate(texels.tri_pos.astype(np.float64)):
        for c, p in enumerate(tri):
            where.setdefault(tuple(np.round(p, 4)), []).append((t, c))
    seen = set()
    for mesh in tree["meshes"]:
        for prim in mesh["primitives"]:
            page = tree["materials"][prim["material"]]["extensions"]["MSFT_lightmap"][
                "extras"]["page"]
            pos = _accessor(tree, blob, prim["attributes"]["POSITION"]).astype(np.float64)
            uv1 = _accessor(tree, blob, prim["attributes"]["TEXCOORD_1"]).astype(np.float64)
            index = _accessor(tree, blob, prim["indices"]).ravel().astype(np.int64)
            assert uv1.min() >= 0 and uv1.max() <= 1
            texel = uv1 * [16, 16] + [0, 16 * page]  # back in the stacked atlas's texels
            for corners in index.reshape(-1, 3):
                # the layout triangle with all three corners: the one both lists share
                sets = [{t for t, _ in where[tuple(np.round(pos[k], 4))]} for k in corners]
                (t,) = set.intersection(*sets)
                seen.add(t)
                for k in corners:
                    c = dict(where[tuple(np.round(pos[k], 4))])[t]
                    # float32 UVs of at most 64 texels: |error| <= 64 eps, well under 1e-4
                    np.testing.assert_allclose(texel[k], texels.tri_uv[t, c], atol=1e-4)
    assert seen == set(range(len(texels.tri_pos)))


def test_each_page_texture_is_its_rows_of_the_exr(paged):
    texels = BakeFolder(paged).texels()
    tree, blob = split_glb((paged / "baked.glb").read_bytes())
    exr = np.split(read_image(paged / "lightmap.exr").astype(np.float64), texels.pages)
    for m in tree["materials"]:
        lm = m.get("extensions", {}).get("MSFT_lightmap")
        if lm is None:
            continue
        decoded, bound = rgbm_lightmap(tree, blob, lm)  # RGBM's 8-bit quantisation bound
        assert np.all(np.abs(decoded - exr[lm["extras"]["page"]]) <= bound)


def test_no_preview_shows_the_stacked_atlas(paged):
    # --no-preview: preview.png is the tone-mapped radiance atlas, not a gi-view render
    assert Image.open(paged / "preview.png").size == (16, 16 * BakeFolder(paged).texels().pages)


def test_the_paged_glbs_are_valid(paged):
    assert validate(paged / "baked.glb")["numErrors"] == 0
    assert validate(paged / "baked_unlit.glb")["numErrors"] == 0
    tree, _ = split_glb((paged / "baked_unlit.glb").read_bytes())
    assert len(tree["materials"]) == BakeFolder(paged).texels().pages


def test_the_web_page_has_a_direct_texture_a_page(paged, tmp_path):
    site = tmp_path / "site"
    r = run_gi("web", paged, "-o", site, timeout=300)
    assert r.returncode == 0, r.stderr
    pages = BakeFolder(paged).texels().pages
    direct = json.loads((site / "gi-site.json").read_text())["direct"]
    assert [d["png"] for d in direct] == ["direct.png"] + [f"direct_{k}.png"
                                                           for k in range(1, pages)]
    assert all((site / d["png"]).is_file() for d in direct)
