"""One packing of every chart of a scene (gi.atlas.charts) into atlas pages, by xatlas's packer.

xatlas packs a UV mesh's islands by their rasterised shapes (not their bounding boxes), turned
to fit, `padding` texels apart, at one texel density; what one page of the given side cannot
hold goes on the next page. Its islands are found by where their UVs lie (two charts drawn over
each other would be one island), so the charts are first laid apart in world units on shelves
(`shelf_pack`), a gap between each.

With a resolution R the density is nearly the largest at which the charts fit one R x R page
(`pack_to_fit`); charts too many for one page even at a small density take several pages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gi.atlas.charts import Charts
from gi.core.isolate import outlive, run_isolated


@dataclass
class Packing:
    """Where the packer put every face: its page and its corners in that page's texels."""

    uv: np.ndarray  # (F, 3, 2) float64 texel coordinates within the page
    page: np.ndarray  # (F,) int64
    pages: int
    width: int  # every page's size
    height: int
    density: float  # texels per metre


def shelf_pack(sizes: np.ndarray, width: int) -> tuple[np.ndarray, int]:
    """(n, 2) integer lower-left offsets for rectangles `sizes` (n, 2) (width, height) on
    shelves `width` wide, tallest first (next-fit decreasing height), and the height used. A
    rectangle wider than `width` gets a shelf of its own."""
    order = np.argsort(-sizes[:, 1], kind="stable")
    out = np.zeros((len(sizes), 2), np.int64)
    x = y = shelf = 0
    for k in order:
        w, h = int(sizes[k, 0]), int(sizes[k, 1])
        if x + w > width and x > 0:  # this shelf is full: start the next above it
            y += shelf
            x, shelf = 0, 0
        out[k] = (x, y)
        x += w
        shelf = max(shelf, h)
    return out, y + shelf


def uv_mesh(charts: Charts) -> tuple[np.ndarray, np.ndarray]:
    """(V, 2) float32 vertices and (F, 3) uint32 faces of the charts laid apart in world units,
    for xatlas's UV-mesh input."""
    count = charts.count
    lo = np.full((count, 2), np.inf)
    hi = np.full((count, 2), -np.inf)
    np.minimum.at(lo, charts.chart, charts.corners.min(axis=1))
    np.maximum.at(hi, charts.chart, charts.corners.max(axis=1))
    extent = hi - lo
    unit = max(float(np.median(extent.max(axis=1))), 1e-30) / 64  # shelf grid, world units
    sizes = np.ceil(extent / unit).astype(np.int64) + 2  # a gap of a grid step or more
    width = int(np.ceil(np.sqrt((sizes[:, 0] * sizes[:, 1]).sum()))) + int(sizes[:, 0].max())
    offsets, _ = shelf_pack(sizes, width)
    placed = charts.corners - lo[charts.chart][:, None, :] + (offsets[charts.chart] + 1)[
        :, None, :] * unit
    vertices = np.zeros((int(charts.vertex.max()) + 1, 2))
    vertices[charts.vertex.ravel()] = placed.reshape(-1, 2)
    # float32 (xatlas's input) keeps ~1e-7 of the laid-out extent: far below a texel
    return vertices.astype(np.float32), charts.vertex.astype(np.uint32)


def _xatlas_pack_uv(vertices: np.ndarray, faces: np.ndarray, padding: int, density: float,
                    side: int) -> tuple[np.ndarray, np.ndarray, int, int, int]:
    import xatlas

    atlas = xatlas.Atlas()
    outlive(atlas)  # its destructor can hang (gi.core.isolate.outlive)
    atlas.add_uv_mesh(vertices, faces)
    pack = xatlas.PackOptions()
    pack.padding = padding
    pack.bilinear = True
    pack.texels_per_unit = float(density)
    pack.resolution = int(side)
    atlas.generate(xatlas.ChartOptions(), pack)
    _, indices, uv = atlas.get_mesh(0)
    page_of_vertex = np.asarray(atlas.get_mesh_vertex_assignment(0)[0], np.int64)
    indices = np.asarray(indices, np.int64)
    corners = np.asarray(uv, float)[indices] * [atlas.width, atlas.height]
    return corners, page_of_vertex[indices[:, 0]], int(atlas.atlas_count), int(atlas.width), \
        int(atlas.height)


PROXY_TRIANGLES = 32  # a chart of more triangles may be packed as its convex hull ...
HULL_SLACK = 1.05  # ... when the hull adds at most 5% to its area


def packing_proxy(charts: Charts) -> Charts:
    """The charts as the packer needs to see them: a chart of many triangles whose convex
    hull is nearly its shape (a terrain tile, a wall, a cylinder's side) as the hull's fan of
    triangles, which covers it (so nothing packed beside it can overlap it) in a handful of
    triangles instead of thousands; the other charts as they are. The packer's cost grows with
    the triangles it rasterises (bench_atlas.py's city: 1.1 M triangles in 1,507 charts go to
    it as 378k; the temple's 107k as 50k)."""
    from scipy.spatial import ConvexHull, QhullError

    count = charts.count
    order = np.argsort(charts.chart, kind="stable")
    bounds = np.searchsorted(charts.chart[order], np.arange(count + 1))
    area = np.bincount(charts.chart, chart_area(charts), minlength=count)
    corners, vertex, chart = [], [], []
    base = 0
    for c in range(count):
        faces = order[bounds[c]:bounds[c + 1]]
        tri, ids = charts.corners[faces], charts.vertex[faces]
        if len(faces) > PROXY_TRIANGLES:
            points = tri.reshape(-1, 2)
            try:
                hull = ConvexHull(points)
            except QhullError:  # all on a line: packed as it is
                hull = None
            if hull is not None and hull.volume <= HULL_SLACK * area[c]:
                ring = hull.vertices  # counter-clockwise
                k = np.arange(1, len(ring) - 1)
                fan = np.stack([np.zeros_like(k), k, k + 1], axis=1)
                tri, ids = points[ring][fan], fan
        _, local = np.unique(ids, return_inverse=True)
        local = local.reshape(-1, 3)
        corners.append(tri)
        vertex.append(local + base)
        chart.append(np.full(len(tri), c))
        base += int(local.max()) + 1
    return Charts(np.concatenate(corners), np.concatenate(vertex), np.concatenate(chart))


def chart_transforms(src: np.ndarray, dst: np.ndarray, chart: np.ndarray,
                     count: int) -> np.ndarray:
    """(count, 3, 2) the affine map [x, y, 1] @ M of each chart that takes its corners `src`
    (F, 3, 2) to `dst`: what the packer did to it (a turn, a stretch to whole texels, a move),
    by least squares over its corners (exact up to float32's rounding of the packer's UVs)."""
    x = np.concatenate([src.reshape(-1, 2), np.ones((src.size // 2, 1))], axis=1)
    y = dst.reshape(-1, 2)
    c = np.repeat(chart, 3)
    xtx = np.zeros((count, 3, 3))
    xty = np.zeros((count, 3, 2))
    np.add.at(xtx, c, x[:, :, None] * x[:, None, :])
    np.add.at(xty, c, x[:, :, None] * y[:, None, :])
    return np.linalg.pinv(xtx) @ xty  # pinv: a sliver's corners in a line fix no unique map


def pack_at(charts: Charts, padding: int, density: float, side: int,
            proxy: Charts | None = None) -> Packing:
    """The charts packed at `density` texels per metre onto pages `side` texels square
    (0: one page as big as it needs), each chart as `proxy` (packing_proxy's, made here when
    not given) shows it to the packer and then moved as its proxy was."""
    proxy = packing_proxy(charts) if proxy is None else proxy
    vertices, faces = uv_mesh(proxy)
    # xatlas's packer sees the charts in world units: density is its texels per unit
    corners, page, pages, w, h = run_isolated(_xatlas_pack_uv, vertices, faces, padding,
                                              density, side, what="xatlas (the UV packer)",
                                              imports=("xatlas",))
    move = chart_transforms(proxy.corners, corners, proxy.chart, charts.count)
    m = move[charts.chart]  # (F, 3, 2)
    uv = np.einsum("fkj,fjd->fkd", charts.corners, m[:, :2]) + m[:, None, 2]
    chart_page = np.zeros(charts.count, np.int64)
    chart_page[proxy.chart] = page
    return Packing(uv, chart_page[charts.chart], pages, w, h, density)


def pack_to_fit(charts: Charts, padding: int, side: int, proxy: Charts | None = None,
                tries: int = 8) -> Packing:
    """The charts on one `side` x `side` page at nearly the largest density that fits: one
    packing unbounded at a first guess measures how big they come out, the density is scaled
    to that (packed size grows about linearly with density), then trimmed 4% a try until they
    fit. Charts too many for one page even after `tries` trims take several pages."""
    area = float(chart_area(charts).sum())
    guess = 0.7 * side / np.sqrt(max(area, 1e-30))  # shapes and padding fill about 70%
    proxy = packing_proxy(charts) if proxy is None else proxy
    free = pack_at(charts, padding, guess, 0, proxy)
    density = guess * 0.99 * side / max(free.width, free.height)
    packed = None
    for _ in range(tries):
        packed = pack_at(charts, padding, density, side, proxy)
        if packed.pages == 1:
            return packed
        density *= 0.96 if packed.pages == 2 else 0.8
    return packed  # pages: more charts than one page holds
def chart_area(charts: Charts) -> np.ndarray:
    """(F,) each face's area in its chart (m^2)."""
    e1 = charts.corners[:, 1] - charts.corners[:, 0]
    e2 = charts.corners[:, 2] - charts.corners[:, 0]
    return 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
