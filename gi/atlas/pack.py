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
from gi.core.isolate import run_isolated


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


def pack_at(charts: Charts, padding: int, density: float, side: int) -> Packing:
    """The charts packed at `density` texels per metre onto pages `side` texels square
    (0: one page as big as it needs)."""
    vertices, faces = uv_mesh(charts)
    # xatlas's packer sees the charts in world units: density is its texels per unit
    corners, page, pages, w, h = run_isolated(_xatlas_pack_uv, vertices, faces, padding,
                                              density, side, what="xatlas (the UV packer)")
    return Packing(corners, page, pages, w, h, density)


def pack_to_fit(charts: Charts, padding: int, side: int, tries: int = 8) -> Packing:
    """The charts on one `side` x `side` page at nearly the largest density that fits: one
    packing unbounded at a first guess measures how big they come out, the density is scaled
    to that (packed size grows about linearly with density), then trimmed 4% a try until they
    fit. Charts too many for one page even at a sixth of the first density take several."""
    area = float(chart_area(charts).sum())
    guess = 0.7 * side / np.sqrt(max(area, 1e-30))  # shapes and padding fill about 70%
    free = pack_at(charts, padding, guess, 0)
    density = guess * 0.99 * side / max(free.width, free.height)
    packed = None
    for _ in range(tries):
        packed = pack_at(charts, padding, density, side)
        if packed.pages == 1:
            return packed
        density *= 0.96 if packed.pages == 2 else 0.8
    return packed  # pages: more charts than one page holds
def chart_area(charts: Charts) -> np.ndarray:
    """(F,) each face's area in its chart (m^2)."""
    e1 = charts.corners[:, 1] - charts.corners[:, 0]
    e2 = charts.corners[:, 2] - charts.corners[:, 0]
    return 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
