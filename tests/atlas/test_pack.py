"""Large and paged atlases: charts made in pieces (gi.atlas.charts), every chart of a scene in
one packing at one texel density (gi.atlas.pack), pages where one cannot hold them."""

import dataclasses

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from gi.atlas.raster import build_atlases, overlapping_texels, triangle_arrays
from gi.atlas.uv import UVSettings, lightmap_layouts
from gi.scene.builtin import load_builtin
from gi.scene.model import Material, Mesh, Scene

F32 = np.finfo(np.float32).eps


def _one_density(layout, scene, density=None):
    """Every chart at one texel density, but for xatlas's packer stretching each chart on each
    axis until its extent is a whole number of texels: UV area / (world area x density^2) lies
    in [1, Ex Ey / ((Ex - 1)(Ey - 1))] for a chart of extent Ex x Ey texels (its extent before
    was more than E - 1), less float32's rounding of the UVs. Without `density`, the smallest
    ratio stands for it."""
    uv = layout.uv
    uv_area = 0.5 * np.abs((uv[:, 1, 0] - uv[:, 0, 0]) * (uv[:, 2, 1] - uv[:, 0, 1])
                           - (uv[:, 1, 1] - uv[:, 0, 1]) * (uv[:, 2, 0] - uv[:, 0, 0]))
    pos, _, _ = triangle_arrays(scene, layout)
    world = 0.5 * np.linalg.norm(np.cross(pos[:, 1] - pos[:, 0], pos[:, 2] - pos[:, 0]), axis=1)
    count = layout.chart_count
    lo = np.full((count, 2), np.inf)
    hi = np.full((count, 2), -np.inf)
    np.minimum.at(lo, layout.chart, uv.min(axis=1))
    np.maximum.at(hi, layout.chart, uv.max(axis=1))
    extent = np.round(hi - lo)[layout.chart]
    stretch = np.prod(extent / np.maximum(extent - 1, 1e-9), axis=1)
    ratio = uv_area / world
    d2 = density ** 2 if density else ratio.min()
    # float32 corners, `side` texels at most: side eps each, over edges of >= 1 texel
    tol = 4 * max(layout.width, layout.height) * F32 / np.maximum(uv_area, 1) ** 0.5
    assert np.all(ratio >= d2 * (1 - tol)), (ratio / d2).min()
    assert np.all(ratio <= d2 * stretch * (1 + tol)), (ratio / d2 / stretch).max()


def _owned_and_apart(atlas, padding):
    """Every triangle owns a texel, no texel is covered twice, and texels of different charts
    lie at least `padding` apart (so bilinear taps and dilation stay in a chart)."""
    lay = atlas.layout
    owned = np.zeros(len(lay.uv), bool)
    owned[atlas.triangle[atlas.mask]] = True
    assert owned.all()
    assert overlapping_texels(atlas) == 0
    chart = np.where(atlas.mask, lay.chart[np.maximum(atlas.triangle, 0)], -1)
    count = np.zeros(chart.shape, np.int32)
    for c in np.unique(chart[chart >= 0]):
        count += binary_dilation(chart == c, np.ones((3, 3)), iterations=padding // 2)
    assert count.max() <= 1


def _counting_pieces(monkeypatch):
    import gi.atlas.charts as charts

    seen = []
    isolated = charts.run_isolated

    def counting(fn, pieces, *args, **kw):
        seen.extend(pieces)
        return isolated(fn, pieces, *args, **kw)

    monkeypatch.setattr(charts, "run_isolated", counting)
    return seen


def test_a_large_atlas_charts_pieces_once_and_packs_every_chart_together(rt, monkeypatch):
    import gi.atlas.charts as charts
    import gi.atlas.uv as atlas_uv

    monkeypatch.setattr(atlas_uv, "XATLAS_MAX_TRIANGLES", 10)  # past the one-search limit
    monkeypatch.setattr(charts, "PIECE_TRIANGLES", 4)  # and every block cut in pieces
    base = load_builtin("builtin:cornell")
    seen = _counting_pieces(monkeypatch)
    lightmap_layouts(base, UVSettings(resolution=256))
    alone = len(seen)
    seen.clear()
    moved = [dataclasses.replace(m, name=m.name + "-copy", positions=m.positions + [3, 0, 0])
             for m in base.meshes]
    scene = dataclasses.replace(base, meshes=base.meshes + moved)
    atlas = build_atlases(rt, scene, UVSettings(resolution=256))[0]
    lay = atlas.layout
    assert lay.method == "xatlas-charts" and lay.pages == 1 and lay.width == lay.height == 256
    assert len(seen) == alone  # a moved copy's pieces are its original's: charted once
    assert max(m.triangle_count for m in seen) <= 4
    _one_density(lay, scene)  # one density across every mesh and piece
    _owned_and_apart(atlas, UVSettings().padding)


def _height_field(cells: int) -> Scene:
    """A smooth 20 m terrain, slopes under 30 degrees: `2 cells^2` triangles."""
    x, z = np.meshgrid(np.linspace(0, 20, cells + 1), np.linspace(0, 20, cells + 1))
    y = 1.5 * np.sin(x / 3.0) * np.cos(z / 4.0)
    v = np.stack([x.ravel(), y.ravel(), z.ravel()], 1)
    i = np.arange(cells)
    r, c = np.meshgrid(i, i, indexing="ij")
    a = (r * (cells + 1) + c).ravel()
    f = np.concatenate([np.stack([a, a + cells + 1, a + 1], 1),
                        np.stack([a + 1, a + cells + 1, a + cells + 2], 1)])
    import trimesh

    n = np.asarray(trimesh.Trimesh(v, f, process=False).vertex_normals)
    return Scene("terrain", [Mesh("terrain", v, f, n, 0)],
                 [Material("ground", np.full(3, 0.5), np.zeros(3))])


def test_a_big_smooth_mesh_gets_real_charts_not_confetti(rt, monkeypatch):
    import gi.atlas.uv as atlas_uv

    monkeypatch.setattr(atlas_uv, "XATLAS_MAX_TRIANGLES", 10)
    scene = _height_field(72)  # 10,368 triangles
    atlas = build_atlases(rt, scene, UVSettings(resolution=512))[0]
    lay = atlas.layout
    # planar charts by normal cut this into hundreds; a chart search keeps it in a few
    assert len(lay.uv) / lay.chart_count >= 100, lay.chart_count
    _owned_and_apart(atlas, UVSettings().padding)
    assert atlas.texel_count / (lay.width * lay.height) >= 0.5


@pytest.mark.parametrize("large", [False, True], ids=["xatlas", "xatlas-charts"])
def test_a_density_one_page_cannot_hold_spills_onto_pages(rt, monkeypatch, large):
    import gi.atlas.uv as atlas_uv

    if large:
        monkeypatch.setattr(atlas_uv, "XATLAS_MAX_TRIANGLES", 10)
    scene = load_builtin("builtin:cornell")
    settings = UVSettings(texel_density=40.0, max_page=64)  # the box's 5 walls alone: 5 pages
    atlas = build_atlases(rt, scene, settings)[0]
    lay = atlas.layout
    assert lay.pages > 1 and lay.width == 64 and lay.height == 64 * lay.pages
    page = lay.face_pages()
    v = lay.uv[:, :, 1]
    assert np.all(v >= page[:, None] * 64) and np.all(v <= (page[:, None] + 1) * 64)
    _one_density(lay, scene, 40.0)  # the density asked for, on every page
    _owned_and_apart(atlas, settings.padding)


def test_a_resolution_always_fits_charts_too_many_take_pages(rt):
    # 91 charts cannot share one 8 x 8 page: each needs 1 + 2 x padding texels a side
    scene = load_builtin("builtin:room")
    lay = lightmap_layouts(scene, UVSettings(resolution=8))[0]
    assert lay.width == lay.page_height == 8 and lay.pages > 1
    small = lightmap_layouts(load_builtin("builtin:cornell"), UVSettings(resolution=64))[0]
    assert small.width == small.height == 64 and small.pages == 1


def _scipy_first_faces(node):
    """The smallest face of each face's component by scipy's connected_components over the
    face-node graph: the independent reference for first_face_of_component."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    count = len(node)
    f = np.arange(count)
    graph = coo_matrix((np.ones(3 * count), (np.tile(f, 3), count + node.T.ravel())),
                       shape=(count + int(node.max()) + 1,) * 2)
    label = connected_components(graph, directed=False)[1][:count]
    first = np.full(label.max() + 1, count)
    np.minimum.at(first, label, f)
    return first[label]


def test_faces_join_into_the_components_scipy_finds():
    from gi.atlas.charts import first_face_of_component

    rng = np.random.default_rng(5)
    for _ in range(200):  # random graphs, sparse to dense, many components to one
        count = int(rng.integers(1, 2000))
        node = rng.integers(0, int(rng.integers(1, 4 * count + 1)), (count, 3))
        assert np.array_equal(first_face_of_component(node), _scipy_first_faces(node))
    strip = np.arange(5000)  # one long strip: face i shares a node with face i + 1
    node = np.stack([strip, strip + 1, strip + 10000], axis=1)
    assert np.array_equal(first_face_of_component(node), np.zeros(5000, np.int64))
