"""Lightmap UVs (paper §6.1): the mesh's own second UV set when valid, else xatlas.

The result is an `AtlasLayout` per atlas: every static mesh's triangles with their lightmap
UVs in texel units, ready for the rasteriser (gi.atlas). Meshes bring UVs through TEXCOORD_1;
those outside [0, 1], degenerate, or (found by the rasteriser) overlapping are re-unwrapped
with a warning.

Large scenes: xatlas's chart search grows superlinearly (4.6 s for 20k triangles here, no end in
sight at 82k), so above `XATLAS_MAX_TRIANGLES` an atlas is made piece by piece
(`large_layout`): each mesh of up to `XATLAS_MESH_MAX_TRIANGLES` by xatlas on its own (the
meshes in parallel processes), bigger ones cut into near-planar charts by normal
(gi.atlas.charts), and all the pieces shelf-packed into one atlas (gi.atlas.pack).
"""

from __future__ import annotations

import hashlib
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from gi.atlas.charts import planar_charts
from gi.atlas.pack import pack_square
from gi.core.errors import GiError, SettingError
from gi.core.isolate import run_isolated
from gi.scene.model import Mesh, Scene, triangle_areas

XATLAS_MAX_TRIANGLES = 30_000  # one chart search over the whole atlas up to here
XATLAS_MESH_MAX_TRIANGLES = 20_000  # past it, a mesh of a large atlas gets planar charts
DEFAULT_RESOLUTION = 512
MAX_ATLAS_SIDE = 16384


@dataclass
class AtlasLayout:
    """One atlas: triangles of one or more meshes, UVs in texels (0..width, 0..height)."""

    width: int
    height: int
    mesh_ids: np.ndarray  # (F,) which scene mesh each triangle came from
    face_ids: np.ndarray  # (F,) the triangle's index within that mesh
    uv: np.ndarray  # (F, 3, 2) float64 texel coordinates of each corner
    chart: np.ndarray  # (F,) chart index within this atlas
    method: str  # "texcoord1" | "xatlas" | "xatlas-per-mesh" | "planar-charts" | "xatlas+planar"
    seconds: float = 0.0
    warnings: list[str] = field(default_factory=list)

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
        warnings.append(f"{triangles} triangles: past xatlas's practical size "
                        f"({XATLAS_MAX_TRIANGLES}), unwrapping each mesh on its own instead "
                        f"(planar charts by normal past {XATLAS_MESH_MAX_TRIANGLES})")
        layout = large_layout(group, settings, progress)
    else:
        layout = xatlas_layout(group, settings)
    layout.warnings = warnings + layout.warnings
    layout.seconds = time.perf_counter() - t0
    return layout


def texcoord1_layout(mesh_id: int, mesh: Mesh, settings: UVSettings) -> AtlasLayout:
    side = settings.resolution
    if settings.texel_density is not None:
        side = side_from_density([mesh], settings.texel_density)
    uv = mesh.uv1[mesh.faces] * side
    return AtlasLayout(side, side, np.full(len(mesh.faces), mesh_id),
                       np.arange(len(mesh.faces)), uv, _uv_charts(mesh.faces, mesh.uv1),
                       "texcoord1")


def side_from_density(meshes: list[Mesh], density: float) -> int:
    area = sum(_surface_area(m) for m in meshes)
    side = int(np.ceil(np.sqrt(area) * density * 1.3))  # ~75% packing efficiency
    if side > MAX_ATLAS_SIDE:
        raise GiError(f"texel density {density}/m needs a {side}^2 atlas: lower UVSettings.texel_density")
    return max(side, 8)


def _surface_area(mesh: Mesh) -> float:
    return float(triangle_areas(mesh.positions[mesh.faces]).sum())


def _uv_charts(faces: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Chart index per face: faces joined by shared UV corners (same vertex, same UV)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    # vertices that share a UV position are one node (xatlas splits seams into new vertices)
    key = np.round(uv * 2**20).astype(np.int64)
    _, node = np.unique(key[:, 0] * (2**22) + key[:, 1], return_inverse=True)
    node = node.ravel()[faces]
    f = np.arange(len(faces))
    rows = np.concatenate([f, f, f])
    cols = len(faces) + np.concatenate([node[:, 0], node[:, 1], node[:, 2]])
    n = len(faces) + int(node.max()) + 1
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    _, chart = np.unique(labels[: len(faces)], return_inverse=True)
    return chart.ravel()


def xatlas_layout(group: list[tuple[int, Mesh]], settings: UVSettings) -> AtlasLayout:
    """xatlas charts and packing. With a texel density, the atlas is as big as it needs to be;
    with a resolution R, exactly R x R: the density starts from the surface area and shrinks
    until the charts fit one atlas."""
    meshes = [m for _, m in group]
    if settings.texel_density is not None:
        side_from_density(meshes, settings.texel_density)  # refuses absurd densities
        atlas = _xatlas_pack(meshes, settings, settings.texel_density, 0)
        if atlas.atlas_count > 1:
            raise GiError("the charts do not fit one atlas: lower UVSettings.texel_density")
    else:
        res = settings.resolution
        area = sum(_surface_area(m) for m in meshes)
        density = 0.8 * res / np.sqrt(max(area, 1e-30))
        for _ in range(12):
            atlas = _xatlas_pack(meshes, settings, density, res)
            if atlas.atlas_count == 1:
                break
            density *= 0.85
        else:
            raise GiError(f"the charts do not fit one {res}x{res} atlas: raise UVSettings.resolution")
    w, h = atlas.width, atlas.height
    mesh_ids, face_ids, uvs, charts = [], [], [], []
    chart_base = 0
    for k, (mesh_id, mesh) in enumerate(group):
        indices, uv = atlas.meshes[k]
        uv_t = np.asarray(uv, float) * [w, h]
        uvs.append(uv_t[np.asarray(indices, np.int64)])
        mesh_ids.append(np.full(len(indices), mesh_id))
        face_ids.append(np.arange(len(indices)))
        c = _uv_charts(np.asarray(indices, np.int64), np.asarray(uv, float)) + chart_base
        chart_base = int(c.max()) + 1
        charts.append(c)
    return AtlasLayout(w, h, np.concatenate(mesh_ids), np.concatenate(face_ids),
                       np.concatenate(uvs), np.concatenate(charts), "xatlas")


@dataclass
class _Packed:
    """What xatlas made, as plain arrays (so it can cross a process boundary)."""

    atlas_count: int
    width: int
    height: int
    meshes: list  # (indices (F, 3), uv (V, 2) in [0, 1]) per input mesh


def _xatlas_pack(meshes: list[Mesh], settings: UVSettings, density: float,
                 resolution: int) -> _Packed:
    # xatlas 0.0.11 dies of SIGSEGV in about one generate() call in 600 (measured on the
    # Cornell box, with or without OpenCL in the process), so it runs in a child process
    # and a crashed attempt is run again
    return run_isolated(_xatlas_generate, meshes, settings, density, resolution,
                        what="xatlas (the UV unwrapper)")


def _xatlas_generate(meshes: list[Mesh], settings: UVSettings, density: float,
                     resolution: int, fast: bool = False) -> _Packed:
    """`fast`: no chart-growing iterations and block-aligned packing (measured on trimesh
    primitives: 2-3x faster, per-mesh utilisation alike), for the per-mesh unwraps of large
    atlases."""
    import xatlas

    # xatlas has absolute epsilons: hand it the meshes scaled to a unit box (UVs do not
    # change under uniform scale) so 1 mm and 10 km scenes unwrap alike
    pts = np.concatenate([m.positions for m in meshes])
    centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
    scale = float(np.ptp(pts, axis=0).max()) or 1.0
    atlas = xatlas.Atlas()
    for mesh in meshes:
        atlas.add_mesh(((mesh.positions - centre) / scale).astype(np.float32),
                       mesh.faces.astype(np.uint32), mesh.normals.astype(np.float32))
    pack = xatlas.PackOptions()
    pack.padding = settings.padding
    pack.bilinear = True
    pack.texels_per_unit = float(density * scale)
    pack.resolution = int(resolution)
    charts = xatlas.ChartOptions()
    if fast:
        charts.max_iterations = 0
        pack.blockAlign = True
    atlas.generate(charts, pack)
    out = []
    for k in range(len(meshes)):
        _, indices, uv = atlas.get_mesh(k)
        out.append((np.asarray(indices, np.int64), np.asarray(uv, float)))
    return _Packed(int(atlas.atlas_count), int(atlas.width), int(atlas.height), out)


def _xatlas_meshes(meshes: list[Mesh], settings: UVSettings, density: float) -> list[_Packed]:
    """Each mesh's own xatlas atlas at `density` (texels per unit, no size limit), with twice
    the padding, so that packing them at down to half the density keeps `padding` texels."""
    inner = replace(settings, padding=2 * settings.padding)
    return [_xatlas_generate([m], inner, density, 0, fast=True) for m in meshes]


def _content_key(mesh: Mesh, settings: UVSettings, density: float) -> str:
    """What a mesh's own unwrap depends on: its shape up to translation (xatlas sees it
    centred and scaled to a unit box), its faces and normals, the density and padding."""
    p = mesh.positions
    scale = float(np.ptp(p, axis=0).max()) or 1.0
    h = hashlib.sha256()
    for a in (np.round((p - (p.min(axis=0) + p.max(axis=0)) / 2) / scale, 7) + 0.0,
              mesh.faces, np.round(mesh.normals, 7) + 0.0):  # + 0.0: -0.0 is 0.0
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr((round(density * scale, 6), settings.padding)).encode())
    return h.hexdigest()


def _unwrap_in_parallel(meshes: list[Mesh], settings: UVSettings,
                        density: float) -> list[_Packed]:
    """_xatlas_meshes over the meshes, once per distinct content (copies of a mesh moved
    elsewhere share one unwrap), a child process a core (xatlas in its own processes, as
    _xatlas_pack runs it), the meshes dealt out by size."""
    if not meshes:
        return []
    keys = [_content_key(m, settings, density) for m in meshes]
    first, seen = [], set()  # each content's first mesh
    for k, key in enumerate(keys):
        if key not in seen:
            seen.add(key)
            first.append(k)
    workers = max(1, min(os.cpu_count() or 1, len(first)))
    order = sorted(first, key=lambda k: -meshes[k].triangle_count)
    shares = [order[w::workers] for w in range(workers)]
    with ThreadPoolExecutor(workers) as pool:
        parts = list(pool.map(lambda share: run_isolated(
            _xatlas_meshes, [meshes[i] for i in share], settings, density,
            what="xatlas (the UV unwrapper)"), shares))
    unwraps = {keys[i]: packed for share, part in zip(shares, parts)
               for i, packed in zip(share, part)}
    return [unwraps[key] for key in keys]


def _large_pieces(meshes: list[Mesh], small: list[int], settings: UVSettings, d0: float,
                  progress) -> tuple[list, np.ndarray]:
    """large_layout's pieces: per mesh (its index, each face's rectangle, its corners in world
    units, xatlas's indices or None, each face's chart), and every rectangle's extent."""
    unwrapped = dict(zip(small, _unwrap_in_parallel([meshes[k] for k in small], settings, d0)))
    pieces, extent = [], []
    for k, mesh in enumerate(meshes):
        if k in unwrapped:
            p = unwrapped[k]
            indices, uv01 = p.meshes[0]
            corners = uv01[indices] * [p.width, p.height] / d0
            pieces.append((k, np.zeros(len(indices), np.int64), corners, indices,
                           _uv_charts(indices, uv01)))
            extent.append([[p.width / d0, p.height / d0]])
        else:
            chart, corners = planar_charts(mesh.positions, mesh.faces)
            pieces.append((k, chart, corners, None, chart))
            box = np.zeros((int(chart.max()) + 1, 2))
            np.maximum.at(box, chart, corners.max(axis=1))
            extent.append(box)
        if progress:
            progress(k + 1, len(meshes))
    return pieces, np.concatenate(extent)


def large_layout(group: list[tuple[int, Mesh]], settings: UVSettings,
                 progress=None) -> AtlasLayout:
    """An atlas past xatlas's size for one chart search: each mesh of up to
    XATLAS_MESH_MAX_TRIANGLES unwrapped by xatlas alone (in parallel processes), bigger ones
    cut into near-planar charts by normal (gi.atlas.charts), and all of them - a whole mesh's
    atlas, or a planar chart - shelf-packed into one atlas at one texel density (the given
    one, or the largest that fits the resolution; gi.atlas.pack)."""
    meshes = [m for _, m in group]
    small = [k for k, m in enumerate(meshes) if m.triangle_count <= XATLAS_MESH_MAX_TRIANGLES]
    if settings.texel_density is not None:
        side_from_density(meshes, settings.texel_density)  # refuses absurd densities
        d0 = settings.texel_density
    else:
        d0 = 0.9 * settings.resolution / np.sqrt(max(sum(_surface_area(m) for m in meshes),
                                                     1e-30))
    for _ in range(3):  # a density that packs below half of d0: unwrap again at it
        pieces, sizes = _large_pieces(meshes, small, settings, d0, progress)
        offsets, density, w, h = pack_square(
            sizes, settings.padding, None if settings.texel_density else settings.resolution,
            settings.texel_density)
        if offsets is None or not small or density >= 0.5 * d0:
            break
        d0 = density
    if offsets is None or max(w, h) > MAX_ATLAS_SIDE or (small and density < 0.5 * d0):
        raise GiError(f"{len(sizes)} charts do not fit one atlas: raise UVSettings.resolution "
                      "or lower UVSettings.texel_density")
    mesh_ids, face_ids, uvs, charts = [], [], [], []
    base_rect, base_chart = 0, 0
    for k, rect, corners, indices, chart in pieces:
        # a piece's corners from its rectangle's offset; a planar chart's half a texel in, so
        # its texels' centres cover it (a mesh's atlas has its own padding inside)
        inset = 0.5 if indices is None else -settings.padding
        uvs.append(corners * density + offsets[base_rect + rect][:, None, :] + inset)
        mesh_ids.append(np.full(len(corners), group[k][0]))
        face_ids.append(np.arange(len(corners)))
        charts.append(chart + base_chart)
        base_rect += int(rect.max()) + 1
        base_chart += int(chart.max()) + 1
    method = ("xatlas+planar" if 0 < len(small) < len(meshes) else
              "xatlas-per-mesh" if small else "planar-charts")
    return AtlasLayout(int(w), int(h), np.concatenate(mesh_ids), np.concatenate(face_ids),
                       np.concatenate(uvs), np.concatenate(charts), method)


