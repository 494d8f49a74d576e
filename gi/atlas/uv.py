"""Lightmap UVs (paper §6.1): the mesh's own second UV set when valid, else xatlas.

The result is an `AtlasLayout` per atlas: every static mesh's triangles with their lightmap
UVs in texel units, ready for the rasteriser (gi.atlas). Meshes bring UVs through TEXCOORD_1;
those outside [0, 1], degenerate, or (found by the rasteriser) overlapping are re-unwrapped
with a warning.

Large scenes: xatlas's chart search grows superlinearly (4.6 s for 20k triangles here, no end in
sight at 82k), so above `XATLAS_MAX_TRIANGLES` an atlas is made piece by piece
(`large_layout`): every mesh charted in pieces xatlas can afford (gi.atlas.charts, in parallel
processes), then all the charts packed together by xatlas's packer (gi.atlas.pack).

An atlas may have several pages (a texel density that one page cannot hold, or charts too many
for one R x R page): they are stacked in one layout, page k in rows k*page_height.., so every
stage after this one sees one image; the outputs split it (gi.scene.gltf_export). Each page is
then packed `padding` texels in from its edges (xatlas packs up to them), so that charts on
neighbouring pages stay apart in the stacked image as charts on one page do.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from gi.atlas.charts import PIECE_TRIANGLES, chart_of_faces, scene_charts
from gi.atlas.pack import pack_at, pack_to_fit, packing_proxy
from gi.core.errors import GiError, SettingError
from gi.core.isolate import outlive, run_isolated
from gi.scene.model import Mesh, Scene, triangle_areas

XATLAS_MAX_TRIANGLES = 30_000  # one chart search over the whole atlas up to here
DEFAULT_RESOLUTION = 512
MAX_ATLAS_SIDE = 16384
DEFAULT_MAX_PAGE = 4096  # a texel density's pages at most this side (Unity's default: 1024)


@dataclass
class AtlasLayout:
    """One atlas: triangles of one or more meshes, UVs in texels (0..width, 0..height)."""

    width: int
    height: int
    mesh_ids: np.ndarray  # (F,) which scene mesh each triangle came from
    face_ids: np.ndarray  # (F,) the triangle's index within that mesh
    uv: np.ndarray  # (F, 3, 2) float64 texel coordinates of each corner
    chart: np.ndarray  # (F,) chart index within this atlas
    method: str  # "texcoord1" | "xatlas" | "xatlas-charts" (large_layout)
    seconds: float = 0.0
    warnings: list[str] = field(default_factory=list)
    pages: int = 1  # stacked: page k in rows k * page_height .. (k + 1) * page_height

    @property
    def page_height(self) -> int:
        return self.height // self.pages

    def face_pages(self) -> np.ndarray:
        """(F,) the page each triangle lies on."""
        return np.minimum((self.uv[:, :, 1].min(axis=1) // self.page_height).astype(np.int64),
                          self.pages - 1)

    @property
    def chart_count(self) -> int:
        return int(self.chart.max()) + 1 if len(self.chart) else 0

    def utilization(self) -> float:
        """Fraction of the atlas covered by triangles (UV area / atlas area)."""
        e1 = self.uv[:, 1] - self.uv[:, 0]
        e2 = self.uv[:, 2] - self.uv[:, 0]
        area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
        return float(area / (self.width * self.height))


MAX_PADDING = 64


@dataclass(frozen=True)
class UVSettings:
    texel_density: float | None = None  # texels per metre; None: fit `resolution`
    resolution: int = DEFAULT_RESOLUTION  # the atlas side when no density is given
    padding: int = 2  # texels between charts (>= 2, so bilinear taps stay in a chart)
    per_object: bool = False  # one atlas per static mesh instead of one for all
    max_page: int = DEFAULT_MAX_PAGE  # with a texel density: pages at most this side

    def check(self) -> "UVSettings":
        if self.texel_density is not None and not (0 < self.texel_density < 1e7):
            raise SettingError("UVSettings.texel_density", self.texel_density,
                               "a texel density must be positive")
        if not 8 <= self.resolution <= MAX_ATLAS_SIDE:
            raise SettingError("UVSettings.resolution", self.resolution,
                               f"out of range: use 8..{MAX_ATLAS_SIDE}")
        if self.padding < 2:
            raise SettingError("UVSettings.padding", self.padding,
                               "too small: bilinear filtering needs 2")
        if self.padding > MAX_PADDING:
            raise SettingError("UVSettings.padding", self.padding,
                               f"absurd: use at most {MAX_PADDING} texels between charts")
        if not 64 <= self.max_page <= MAX_ATLAS_SIDE:
            raise SettingError("UVSettings.max_page", self.max_page,
                               f"out of range: use 64..{MAX_ATLAS_SIDE}")
        return self


def lightmap_layouts(scene: Scene, settings: UVSettings, progress=None) -> list[AtlasLayout]:
    """Atlases covering every static mesh: one shared, or one per mesh."""
    settings.check()
    static = [(i, m) for i, m in enumerate(scene.meshes) if not m.dynamic]
    if not static:
        raise GiError("the scene has no static meshes to lightmap (all are dynamic)")
    groups = [[im] for im in static] if settings.per_object else [static]
    return [_layout_group(group, settings, progress) for group in groups]


def _given_uvs_valid(mesh: Mesh) -> str | None:
    """None if the mesh's TEXCOORD_1 can be used as is, else why not."""
    uv = mesh.uv1
    if uv is None:
        return "no second UV set"
    if uv.shape != (len(mesh.positions), 2) or not np.all(np.isfinite(uv)):
        return "a broken second UV set"
    if uv.min() < 0 or uv.max() > 1:
        return "second UVs outside [0, 1]"
    t = uv[mesh.faces]
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    if np.any(np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) < 1e-12):
        return "second UVs with zero-area triangles"
    return None


def _layout_group(group: list[tuple[int, Mesh]], settings: UVSettings, progress) -> AtlasLayout:
    t0 = time.perf_counter()
    warnings = []
    if len(group) == 1 or all(m.uv1 is not None for _, m in group):
        reasons = [(m.name, _given_uvs_valid(m)) for _, m in group]
        if len(group) == 1 and reasons[0][1] is None:
            layout = texcoord1_layout(group[0][0], group[0][1], settings)
            layout.seconds = time.perf_counter() - t0
            return layout
        for name, why in reasons:
            if why not in (None, "no second UV set"):
                warnings.append(f"mesh {name!r} has {why}: re-unwrapping it")
    triangles = sum(m.triangle_count for _, m in group)
    if triangles > XATLAS_MAX_TRIANGLES:
        warnings.append(f"{triangles} triangles: past xatlas's practical size for one chart "
                        f"search ({XATLAS_MAX_TRIANGLES}), charting each mesh in pieces of up "
                        f"to {PIECE_TRIANGLES} and packing the charts together")
        layout = large_layout(group, settings, progress)
    else:
        layout = xatlas_layout(group, settings)
    if layout.pages > 1:
        warnings.append(
            f"the charts take {layout.pages} pages of {layout.width}x{layout.page_height}"
            + (": raise the resolution for one" if settings.texel_density is None
               else f" at {settings.texel_density:g} texels/m"))
    layout.warnings = warnings + layout.warnings
    layout.seconds = time.perf_counter() - t0
    return layout


def texcoord1_layout(mesh_id: int, mesh: Mesh, settings: UVSettings) -> AtlasLayout:
    side = settings.resolution
    if settings.texel_density is not None:
        side = side_from_density([mesh], settings.texel_density)
    uv = mesh.uv1[mesh.faces] * side
    return AtlasLayout(side, side, np.full(len(mesh.faces), mesh_id),
                       np.arange(len(mesh.faces)), uv, chart_of_faces(mesh.faces, mesh.uv1),
                       "texcoord1")


def side_from_density(meshes: list[Mesh], density: float) -> int:
    area = sum(_surface_area(m) for m in meshes)
    side = int(np.ceil(np.sqrt(area) * density * 1.3))  # ~75% packing efficiency
    if side > MAX_ATLAS_SIDE:
        raise GiError(f"texel density {density}/m needs a {side}^2 atlas: lower UVSettings.texel_density")
    return max(side, 8)


def _surface_area(mesh: Mesh) -> float:
    return float(triangle_areas(mesh.positions[mesh.faces]).sum())


def xatlas_layout(group: list[tuple[int, Mesh]], settings: UVSettings) -> AtlasLayout:
    """xatlas charts and packing. With a texel density, the atlas is as big as it needs to be,
    or pages of UVSettings.max_page past that; with a resolution R, exactly R x R: the density
    starts from the surface area and shrinks until the charts fit one page, and charts too many
    for one page even then take several R x R pages."""
    meshes = [m for _, m in group]
    if settings.texel_density is not None:
        side_from_density(meshes, settings.texel_density)  # refuses absurd densities
        density, side = settings.texel_density, settings.max_page
        atlas = _xatlas_pack(meshes, settings, density, 0)
        if max(atlas.width, atlas.height) > side:
            atlas = _xatlas_pack(meshes, settings, density, side)
    else:
        side = settings.resolution
        area = sum(_surface_area(m) for m in meshes)
        density = 0.8 * side / np.sqrt(max(area, 1e-30))
        for _ in range(SHRINK_STEPS):
            atlas = _xatlas_pack(meshes, settings, density, side)
            if atlas.atlas_count == 1:
                break
            density *= 0.85
    border = 0
    if atlas.atlas_count > 1:  # pages: each packed a border in from its edges (see the top)
        border = settings.padding
        atlas = _xatlas_pack(meshes, settings, density, side - 2 * border)
    w, h = (side, side) if atlas.atlas_count > 1 else (atlas.width, atlas.height)
    mesh_ids, face_ids, uvs, charts = [], [], [], []
    chart_base = 0
    for k, (mesh_id, mesh) in enumerate(group):
        indices, uv, page = atlas.meshes[k]
        uv_t = uv * [atlas.width, atlas.height] + border + (page * h)[:, None] * [0.0, 1.0]
        uvs.append(uv_t[indices])
        mesh_ids.append(np.full(len(indices), mesh_id))
        face_ids.append(np.arange(len(indices)))
        c = chart_of_faces(indices, np.column_stack([uv, page])) + chart_base
        chart_base = int(c.max()) + 1
        charts.append(c)
    return AtlasLayout(w, h * atlas.atlas_count, np.concatenate(mesh_ids),
                       np.concatenate(face_ids), np.concatenate(uvs), np.concatenate(charts),
                       "xatlas", pages=atlas.atlas_count)


SHRINK_STEPS = 12  # then pages: 0.85^12 = 0.14 of the first density


@dataclass
class _Packed:
    """What xatlas made, as plain arrays (so it can cross a process boundary)."""

    atlas_count: int
    width: int
    height: int
    meshes: list  # (indices (F, 3), uv (V, 2) in [0, 1], page (V,)) per input mesh


def _xatlas_pack(meshes: list[Mesh], settings: UVSettings, density: float,
                 resolution: int) -> _Packed:
    # xatlas 0.0.11 dies of SIGSEGV in about one generate() call in 600 (measured on the
    # Cornell box, with or without OpenCL in the process), so it runs in a child process
    # and a crashed attempt is run again
    return run_isolated(_xatlas_generate, meshes, settings, density, resolution,
                        what="xatlas (the UV unwrapper)", imports=("xatlas",))


def _xatlas_generate(meshes: list[Mesh], settings: UVSettings, density: float,
                     resolution: int) -> _Packed:
    import xatlas

    # xatlas has absolute epsilons: hand it the meshes scaled to a unit box (UVs do not
    # change under uniform scale) so 1 mm and 10 km scenes unwrap alike
    pts = np.concatenate([m.positions for m in meshes])
    centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
    scale = float(np.ptp(pts, axis=0).max()) or 1.0
    atlas = xatlas.Atlas()
    outlive(atlas)  # its destructor can hang (gi.core.isolate.outlive)
    for mesh in meshes:
        atlas.add_mesh(((mesh.positions - centre) / scale).astype(np.float32),
                       mesh.faces.astype(np.uint32), mesh.normals.astype(np.float32))
    pack = xatlas.PackOptions()
    pack.padding = settings.padding
    pack.bilinear = True
    pack.texels_per_unit = float(density * scale)
    pack.resolution = int(resolution)
    atlas.generate(xatlas.ChartOptions(), pack)
    out = []
    for k in range(len(meshes)):
        _, indices, uv = atlas.get_mesh(k)
        page = np.asarray(atlas.get_mesh_vertex_assignment(k)[0], np.int64)
        out.append((np.asarray(indices, np.int64), np.asarray(uv, float), page))
    return _Packed(int(atlas.atlas_count), int(atlas.width), int(atlas.height), out)


def large_layout(group: list[tuple[int, Mesh]], settings: UVSettings,
                 progress=None) -> AtlasLayout:
    """An atlas past xatlas's size for one chart search: every mesh charted piece by piece
    (gi.atlas.charts), and all the charts of all the meshes packed together at one texel
    density (gi.atlas.pack): the given one, on as many pages as it takes, or the largest at
    which they fit one R x R page. Pages are stacked in one atlas, page k in rows k*R..."""
    meshes = [m for _, m in group]
    charts = scene_charts(meshes, progress)
    proxy = packing_proxy(charts)  # what the packer sees of them, made once
    if settings.texel_density is not None:
        side = settings.max_page
        packed = pack_at(charts, settings.padding, settings.texel_density, side, proxy)
        w, h = packed.width, packed.height
    else:
        side = w = h = settings.resolution
        packed = pack_to_fit(charts, settings.padding, side, proxy)
    border = 0
    if packed.pages > 1:  # pages: each packed a border in from its edges (see the top)
        border = settings.padding
        packed = pack_at(charts, settings.padding, packed.density, side - 2 * border, proxy)
        w = h = side
    uv = packed.uv + border + (packed.page * h)[:, None, None] * [0.0, 1.0]
    mesh_ids = np.concatenate([np.full(m.triangle_count, i) for i, m in group])
    face_ids = np.concatenate([np.arange(m.triangle_count) for _, m in group])
    return AtlasLayout(int(w), int(h * packed.pages), mesh_ids, face_ids, uv, charts.chart,
                       "xatlas-charts", pages=packed.pages)
