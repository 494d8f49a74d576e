"""Charts of a large scene, mesh by mesh: xatlas's chart search on pieces it can afford.

xatlas's chart search grows superlinearly in a mesh's triangles (measured: a 32k-triangle
terrain 1.9 s in one search, 0.66 s in 16 pieces; a noisy 80k one 53 s), so a mesh is cut into
pieces of at most `PIECE_TRIANGLES` (a median split of its faces' centroids along the longest
axis, repeated: compact pieces, a seam only where a cut runs) and each piece is charted on its
own, in parallel processes, once per distinct shape (copies of a mesh moved elsewhere share
one search). What comes back is each chart in world units (metres), ready for one packing of
the whole scene (gi.atlas.pack): charts are cut only where a surface creases or a piece ends,
never into one-triangle confetti, and xatlas's parametrisation keeps them from overlapping.
"""

from __future__ import annotations

import hashlib
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from gi.core.isolate import outlive, run_isolated
from gi.scene.model import Mesh

PIECE_TRIANGLES = 20_000  # one xatlas chart search at most this big (a few seconds here)


@dataclass
class Charts:
    """Charts in world units, face by face, for the faces of one or more meshes."""

    corners: np.ndarray  # (F, 3, 2) float64 each corner's chart coordinates, metres
    vertex: np.ndarray  # (F, 3) int64 the corner's vertex of the chart (shared inside a chart)
    chart: np.ndarray  # (F,) int64 chart index

    @property
    def count(self) -> int:
        return int(self.chart.max()) + 1 if len(self.chart) else 0


def mesh_pieces(mesh: Mesh, limit: int | None = None) -> list[np.ndarray]:
    """The mesh's face indices in pieces of at most `limit` (PIECE_TRIANGLES): the faces split
    at the median of their centroids along the longest axis, until every piece is that small."""
    limit = limit or PIECE_TRIANGLES
    centroid = mesh.positions[mesh.faces].mean(axis=1)
    todo, pieces = [np.arange(mesh.triangle_count)], []
    while todo:
        faces = todo.pop()
        if len(faces) <= limit:
            pieces.append(faces)
            continue
        c = centroid[faces]
        order = np.argsort(c[:, int(np.argmax(np.ptp(c, axis=0)))], kind="stable")
        half = len(faces) // 2
        todo += [faces[order[half:]], faces[order[:half]]]
    return sorted(pieces, key=lambda f: int(f[0]))


def piece_mesh(mesh: Mesh, faces: np.ndarray) -> Mesh:
    """The faces of `mesh` as a mesh of their own (only the vertices they use)."""
    used, local = np.unique(mesh.faces[faces], return_inverse=True)
    return Mesh(mesh.name, mesh.positions[used], local.reshape(-1, 3).astype(np.int64),
                mesh.normals[used], mesh.material)


def piece_charts(mesh: Mesh) -> Charts:
    """xatlas's charts of one mesh (a piece), in its own units: the chart search and a quick
    packing at a density of about 256 texels across the piece, scaled back to metres."""
    import xatlas

    # xatlas has absolute epsilons: it sees the piece centred and scaled to a unit box (UVs
    # do not change under uniform scale), so 1 mm and 10 km pieces chart alike
    p = mesh.positions
    centre = (p.min(axis=0) + p.max(axis=0)) / 2
    scale = float(np.ptp(p, axis=0).max()) or 1.0
    atlas = xatlas.Atlas()
    outlive(atlas)  # its destructor can hang (gi.core.isolate.outlive)
    atlas.add_mesh(((p - centre) / scale).astype(np.float32), mesh.faces.astype(np.uint32),
                   mesh.normals.astype(np.float32))
    charts = xatlas.ChartOptions()
    charts.max_iterations = 0  # no chart-growing iterations: 2-3x faster, charts alike
    pack = xatlas.PackOptions()
    area = float(np.linalg.norm(np.cross(p[mesh.faces[:, 1]] - p[mesh.faces[:, 0]],
                                         p[mesh.faces[:, 2]] - p[mesh.faces[:, 0]]),
                                axis=1).sum()) / 2
    pack.texels_per_unit = float(256 * scale / np.sqrt(max(area, 1e-30)))
    pack.padding = 1
    pack.blockAlign = True
    atlas.generate(charts, pack)
    _, indices, uv = atlas.get_mesh(0)
    indices = np.asarray(indices, np.int64)
    chart = chart_of_faces(indices, np.asarray(uv, float))
    corners = np.asarray(uv, float)[indices] * [atlas.width, atlas.height]
    return Charts(unstretch(corners, p[mesh.faces], chart), indices, chart)


def unstretch(corners: np.ndarray, tri: np.ndarray, chart: np.ndarray) -> np.ndarray:
    """Charts back in metres: xatlas's packer stretches each chart on each axis so that its
    extent is a whole number of texels, so each chart's two scales are found again by least
    squares, from its edges: |e|^2 = a du^2 + b dv^2 with a = 1/s_u^2, b = 1/s_v^2 (exact for
    a flat chart, whose parametrisation is isometric up to those scales)."""
    count = int(chart.max()) + 1
    d = corners[:, [1, 2, 0]] - corners  # (F, 3, 2) the UV edges
    length2 = np.sum((tri[:, [1, 2, 0]] - tri) ** 2, axis=2)  # (F, 3) their 3D lengths^2
    du2, dv2 = d[..., 0] ** 2, d[..., 1] ** 2

    def per_chart(x: np.ndarray) -> np.ndarray:
        return np.bincount(chart, x.sum(axis=1), minlength=count)

    m11, m12, m22 = per_chart(du2 * du2), per_chart(du2 * dv2), per_chart(dv2 * dv2)
    r1, r2 = per_chart(du2 * length2), per_chart(dv2 * length2)
    det = m11 * m22 - m12 * m12
    ok = det > 1e-9 * np.maximum(m11 * m22, 1e-300)
    a = np.where(ok, (r1 * m22 - r2 * m12) / np.where(ok, det, 1), 0)
    b = np.where(ok, (m11 * r2 - m12 * r1) / np.where(ok, det, 1), 0)
    # a chart whose edges cannot tell the axes apart (a sliver): one scale, from its area
    area_uv = per_chart(np.abs(d[:, 0, 0] * d[:, 2, 1] - d[:, 0, 1] * d[:, 2, 0])[:, None])
    area_3d = per_chart(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                       axis=1)[:, None])
    uniform = area_3d / np.maximum(area_uv, 1e-300)
    bad = ~ok | (a <= 0) | (b <= 0)
    a, b = np.where(bad, uniform, a), np.where(bad, uniform, b)
    return corners * np.sqrt(np.stack([a, b], axis=1))[chart][:, None, :]


def chart_of_faces(faces: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Chart index per face: faces joined by shared UV corners (same vertex, same UV; `uv`
    (V, k) may carry a page index as a third column). Charts are numbered in the order of
    their first face."""
    # vertices that share a UV position are one node (xatlas splits seams into new vertices)
    key = np.round(uv * 2**20).astype(np.int64)
    _, node = np.unique(key, axis=0, return_inverse=True)
    _, chart = np.unique(first_face_of_component(node.ravel()[faces]), return_inverse=True)
    return chart.ravel()


def first_face_of_component(node: np.ndarray) -> np.ndarray:
    """(F,) for faces whose corners are the graph nodes `node` (F, 3), faces sharing a node
    being joined: the smallest face index of each face's connected component. Labels start as
    the face's own index and only fall: each round a face takes the least label at its
    nodes, then follows its label's label to the end (pointer jumping, so a long strip
    settles in log rounds, not one face a round). At the fixed point adjacent faces agree, so
    a component has one label, a face of it, no larger than its least face's own: that face.
    (What scipy.sparse.csgraph.connected_components gives, tested against it, without its
    import: 0.3 s on the atlas's critical path.)"""
    label = np.arange(len(node))
    at_node = np.empty(int(node.max(initial=-1)) + 1, np.int64)
    while True:
        at_node.fill(len(node))
        np.minimum.at(at_node, node.ravel(), np.repeat(label, 3))
        new = np.minimum(label, at_node[node].min(axis=1))
        while True:
            jumped = new[new]
            if np.array_equal(jumped, new):
                break
            new = jumped
        if np.array_equal(new, label):
            return label
        label = new


def content_key(mesh: Mesh) -> str:
    """What a piece's charts depend on: its shape up to translation (xatlas sees it centred and
    scaled to a unit box), its faces and normals."""
    p = mesh.positions
    scale = float(np.ptp(p, axis=0).max()) or 1.0
    h = hashlib.sha256()
    for a in (np.round((p - (p.min(axis=0) + p.max(axis=0)) / 2) / scale, 7) + 0.0,
              mesh.faces, np.round(mesh.normals, 7) + 0.0):  # + 0.0: -0.0 is 0.0
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(f"{scale:.6g}".encode())  # translation changes its last bits
    return h.hexdigest()


def _charts_of(pieces: list[Mesh]) -> list[Charts]:
    return [piece_charts(m) for m in pieces]


def scene_charts(meshes: list[Mesh], progress=None) -> Charts:
    """Every face of `meshes` (in order, mesh after mesh) in charts: each mesh cut into pieces,
    each distinct piece charted once, in batches dealt out by size to a child process a core
    (xatlas crashes now and then: gi.core.isolate runs a batch again)."""
    pieces = [(k, faces, piece_mesh(mesh, faces)) for k, mesh in enumerate(meshes)
              for faces in mesh_pieces(mesh)]
    keys = [content_key(m) for _, _, m in pieces]
    first = list({key: i for i, key in reversed(list(enumerate(keys)))}.values())
    workers = max(1, min(os.cpu_count() or 1, len(first)))
    order = sorted(first, key=lambda i: -pieces[i][2].triangle_count)
    batches = min(len(first), 4 * workers)  # a crash costs a batch; a batch costs a fork
    shares = [order[b::batches] for b in range(batches)]
    done = [0]

    def chart_share(share: list[int]) -> list[Charts]:
        out = run_isolated(_charts_of, [pieces[i][2] for i in share],
                           what="xatlas (the UV unwrapper)", imports=("xatlas",))
        done[0] += len(share)
        if progress:
            progress(done[0], len(first))
        return out

    with ThreadPoolExecutor(workers) as pool:
        parts = list(pool.map(chart_share, shares))
    by_key = {keys[i]: c for share, part in zip(shares, parts) for i, c in zip(share, part)}
    # the pieces' faces back in mesh order, their chart and vertex numbers made global
    offsets = np.cumsum([0] + [m.triangle_count for m in meshes])
    corners = np.empty((offsets[-1], 3, 2))
    vertex = np.empty((offsets[-1], 3), np.int64)
    chart = np.empty(offsets[-1], np.int64)
    chart_base = vertex_base = 0
    for (k, faces, _), key in zip(pieces, keys):
        c = by_key[key]
        rows = offsets[k] + faces
        corners[rows], vertex[rows] = c.corners, c.vertex + vertex_base
        chart[rows] = c.chart + chart_base
        chart_base += c.count
        vertex_base += int(c.vertex.max()) + 1
    return Charts(corners, vertex, chart)
