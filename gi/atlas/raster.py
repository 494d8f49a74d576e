"""The lightmap atlas (paper §6.1): per-texel surface samples, rasterised by a kernel.

For each `AtlasLayout` (gi.atlas.uv) the kernels/atlas.cl passes give every texel a triangle
(deterministically, the one covering most of it), a sample point on that triangle, its
position, unit shading normal, albedo and emission, and the texel's coverage. Textured
materials are sampled here, on the host, at the interpolated texture coordinates.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import pyopencl as cl

from gi.atlas.uv import AtlasLayout, lightmap_layouts, xatlas_layout
from gi.core.errors import GiError
from gi.core.runtime import Runtime, check_allocation, device_buffer, get_program, to_device
from gi.scene.model import Scene

BYTES_PER_TEXEL = 4 + 4 + 4 + 12 * 5 + 4  # key, cover, triangle, 5 float3 planes, coverage


@dataclass
class Atlas:
    layout: AtlasLayout
    triangle: np.ndarray  # (H, W) int32: index into the layout's triangles, -1 where empty
    bary: np.ndarray  # (H, W, 3) barycentrics of the sample point on that triangle
    position: np.ndarray  # (H, W, 3) world position of the sample
    normal: np.ndarray  # (H, W, 3) unit shading normal
    albedo: np.ndarray  # (H, W, 3)
    emission: np.ndarray  # (H, W, 3) emitted radiance Le
    coverage: np.ndarray  # (H, W) fraction of the texel covered (sums over triangles)
    seconds: float = 0.0

    @property
    def mask(self) -> np.ndarray:
        return self.triangle >= 0

    @property
    def texel_count(self) -> int:
        return int(self.mask.sum())


def atlas_memory(width: int, height: int) -> int:
    return width * height * BYTES_PER_TEXEL


def triangle_arrays(scene: Scene, layout: AtlasLayout):
    """(positions (F,3,3), normals (F,3,3), material (F,)) of the layout's triangles."""
    pos = np.empty((len(layout.face_ids), 3, 3))
    nrm = np.empty_like(pos)
    mat = np.empty(len(layout.face_ids), np.int32)
    for mesh_id in np.unique(layout.mesh_ids):
        sel = layout.mesh_ids == mesh_id
        mesh = scene.meshes[mesh_id]
        faces = mesh.faces[layout.face_ids[sel]]
        pos[sel] = mesh.positions[faces]
        nrm[sel] = mesh.normals[faces]
        mat[sel] = mesh.material
    return pos, nrm, mat


def rasterize(rt: Runtime, scene: Scene, layout: AtlasLayout) -> Atlas:
    t0 = time.perf_counter()
    w, h = layout.width, layout.height
    n = len(layout.face_ids)
    if n >= 0xFFFFFF:
        raise GiError(f"{n} triangles in one atlas: at most 16,777,214 (use per-object atlases)")
    need = atlas_memory(w, h)
    check_allocation(rt, need, "UVSettings.texel_density or UVSettings.resolution")
    pos, nrm, mat = triangle_arrays(scene, layout)
    table = np.stack([np.stack([m.diffuse, m.emission]) for m in scene.materials]).astype(
        np.float32)
    prg = get_program(rt, "atlas.cl")
    q = rt.queue
    uv_buf = to_device(rt, layout.uv.astype(np.float32))
    key = device_buffer(rt, 4 * w * h)
    cover = device_buffer(rt, 4 * w * h)
    cl.enqueue_fill_buffer(q, key, np.uint32(0), 0, 4 * w * h)
    cl.enqueue_fill_buffer(q, cover, np.int32(0), 0, 4 * w * h)
    if n:
        prg.atlas_cover(q, (n,), None, uv_buf, np.uint32(n), np.int32(w), np.int32(h), key,
                        cover)
    if n:
        _give_orphans_a_texel(rt, layout, key)
    outs = {name: device_buffer(rt, size * w * h) for name, size in
            (("tri", 4), ("bary", 12), ("pos", 12), ("nrm", 12), ("alb", 12), ("emi", 12),
             ("cov", 4))}
    prg.atlas_resolve(q, (w, h), None, key, cover, uv_buf, to_device(rt, pos.astype(np.float32)),
                      to_device(rt, nrm.astype(np.float32)), to_device(rt, mat), to_device(rt, table),
                      np.int32(w), np.int32(h), outs["tri"], outs["bary"], outs["pos"],
                      outs["nrm"], outs["alb"], outs["emi"], outs["cov"])

    def fetch(name, dtype, channels):
        shape = (h, w, channels) if channels > 1 else (h, w)
        out = np.empty(shape, dtype)
        cl.enqueue_copy(q, out, outs[name])
        return out

    atlas = Atlas(layout, fetch("tri", np.int32, 1), fetch("bary", np.float32, 3),
                  fetch("pos", np.float32, 3), fetch("nrm", np.float32, 3),
                  fetch("alb", np.float32, 3), fetch("emi", np.float32, 3),
                  fetch("cov", np.float32, 1))
    apply_textures(scene, atlas)
    atlas.seconds = time.perf_counter() - t0
    return atlas


_ID_MASK = 0xFFFFFF
MAX_ORPHAN_REPAIRS = 20_000  # past this many orphans the texels are too few to share out


def _texel_hash(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """kernels/atlas.cl's texel_hash, in uint32 arithmetic."""
    h = (x.astype(np.uint32) * np.uint32(0x9E3779B1)) ^ (y.astype(np.uint32) *
                                                        np.uint32(0x85EBCA77))
    h ^= h >> np.uint32(15)
    h *= np.uint32(0x2C1B3C6D)
    h ^= h >> np.uint32(12)
    return h & np.uint32(_ID_MASK)


def clipped_area(tri: np.ndarray, x: int, y: int) -> float:
    """Area of a UV triangle (3, 2) inside texel (x, y), float64 (Sutherland-Hodgman)."""
    poly = [p - (x, y) for p in tri]
    for axis, keep_low in ((0, False), (1, False), (0, True), (1, True)):
        out = []
        for i, p in enumerate(poly):
            q = poly[(i + 1) % len(poly)]
            dp = (1.0 - p[axis]) if keep_low else p[axis]
            dq = (1.0 - q[axis]) if keep_low else q[axis]
            if dp >= 0:
                out.append(p)
            if (dp >= 0) != (dq >= 0):
                out.append(p + (q - p) * (dp / (dp - dq)))
        poly = out
        if not poly:
            return 0.0
    pts = np.array(poly)
    return 0.5 * abs(np.dot(pts[:, 0], np.roll(pts[:, 1], -1))
                     - np.dot(pts[:, 1], np.roll(pts[:, 0], -1)))


def _give_orphans_a_texel(rt: Runtime, layout: AtlasLayout, key_buf) -> None:
    """A triangle that touches texels but won none (thin strips sharing a texel column) takes
    its best texel from an owner that keeps at least one other. In id order: deterministic."""
    w, h = layout.width, layout.height
    key = np.empty(w * h, np.uint32)
    cl.enqueue_copy(rt.queue, key, key_buf)
    filled = np.nonzero(key)[0]
    ys, xs = np.divmod(filled, w)
    owner = (key[filled] & np.uint32(_ID_MASK)) ^ _texel_hash(xs, ys)
    counts = np.bincount(owner.astype(np.int64), minlength=len(layout.uv))
    e1 = layout.uv[:, 1] - layout.uv[:, 0]
    e2 = layout.uv[:, 2] - layout.uv[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    orphans = np.nonzero((counts == 0) & (area > 1e-9))[0]
    if not len(orphans):
        return
    if len(orphans) > MAX_ORPHAN_REPAIRS:  # triangles finer than texels: nothing to share out
        layout.warnings.append(
            f"{len(orphans)} triangles are smaller than a texel and own none: a ray that hits "
            "one reads its neighbour's texel (raise the resolution to give each its own)")
        return
    owner_of = np.full(w * h, -1, np.int64)  # each texel's triangle, -1: none
    owner_of[filled] = owner
    for t in orphans:
        tri = layout.uv[t]
        lo = np.clip(np.floor(tri.min(axis=0)).astype(int), 0, [w - 1, h - 1])
        hi = np.clip(np.floor(tri.max(axis=0)).astype(int), 0, [w - 1, h - 1])
        bids = sorted(((clipped_area(tri, x, y), y * w + x)
                       for y in range(lo[1], hi[1] + 1) for x in range(lo[0], hi[0] + 1)),
                      reverse=True)
        for share, texel in bids:
            current = owner_of[texel]
            if share <= 0 or (current >= 0 and counts[current] < 2):
                continue
            if current >= 0:
                counts[current] -= 1
            counts[t] += 1
            owner_of[texel] = t
            y, x = divmod(texel, w)
            key[texel] = (np.uint32(255) << np.uint32(24)) | (
                np.uint32(t) ^ _texel_hash(np.array([x]), np.array([y]))[0])
            break
    cl.enqueue_copy(rt.queue, key_buf, key)


def apply_textures(scene: Scene, atlas: Atlas) -> None:
    """Multiply albedo/emission by their textures at each sample's texture coordinates, and
    the albedo by the mesh's vertex colours (COLOR_0) interpolated there."""
    layout = atlas.layout
    filled = np.nonzero(atlas.mask)
    if not len(filled[0]):
        return
    tri = atlas.triangle[filled]
    mesh_of = layout.mesh_ids[tri]
    # the texels grouped by mesh once (one sort), not a scan of all of them per mesh
    order = np.argsort(mesh_of, kind="stable")
    meshes, starts = np.unique(mesh_of[order], return_index=True)
    for mesh_id, sel in zip(meshes, np.split(order, starts[1:])):
        mesh = scene.meshes[mesh_id]
        mat = scene.materials[mesh.material]
        textured = mesh.uv0 is not None and (mat.albedo_texture is not None
                                             or mat.emission_texture is not None
                                             or mat.metallic_texture is not None)
        if not textured and mesh.color0 is None:
            continue
        faces = mesh.faces[layout.face_ids[tri[sel]]]  # (n, 3) the samples' triangles
        rows, cols = filled[0][sel], filled[1][sel]
        bary = atlas.bary[rows, cols].astype(float)
        if mesh.color0 is not None:
            atlas.albedo[rows, cols] *= np.einsum("nk,nkc->nc", bary, mesh.color0[faces])
        if not textured:
            continue
        st = np.einsum("nk,nkc->nc", bary, mesh.uv0[faces])
        for texture, plane in ((mat.albedo_texture, atlas.albedo),
                               (mat.emission_texture, atlas.emission)):
            if texture is not None:
                plane[rows, cols] *= sample_bilinear(texture, st)
        if mat.metallic_texture is not None:  # the diffuse share: 1 - metallic there
            metal = sample_bilinear(mat.metallic_texture[..., None], st)[:, 0]
            atlas.albedo[rows, cols] *= (1.0 - mat.metallic * metal)[:, None]


def sample_bilinear(image: np.ndarray, st: np.ndarray) -> np.ndarray:
    """Bilinear lookup with wrap-around (glTF's default REPEAT), st in glTF convention."""
    h, w = image.shape[:2]
    x = np.mod(st[:, 0], 1.0) * w - 0.5
    y = np.mod(st[:, 1], 1.0) * h - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, x1 = x0 % w, (x0 + 1) % w
    y0, y1 = y0 % h, (y0 + 1) % h
    return ((image[y0, x0] * (1 - fx) + image[y0, x1] * fx) * (1 - fy)
            + (image[y1, x0] * (1 - fx) + image[y1, x1] * fx) * fy)


def overlapping_texels(atlas: Atlas, tolerance: float = 0.02) -> int:
    """Texels covered more than once (coverage sum > 1): overlapping UVs."""
    return int(np.count_nonzero(atlas.coverage > 1.0 + tolerance))


def build_atlases(rt: Runtime, scene: Scene, settings, progress=None) -> list[Atlas]:
    """Unwrap (gi.atlas.uv) and rasterise every atlas of the scene. A mesh's own TEXCOORD_1
    that turns out to overlap (a texel covered twice) is re-unwrapped, with a warning."""

    atlases = []
    for layout in lightmap_layouts(scene, settings, progress):
        atlas = rasterize(rt, scene, layout)
        overlap = overlapping_texels(atlas)
        if layout.method == "texcoord1" and overlap:
            mesh_id = int(layout.mesh_ids[0])
            name = scene.meshes[mesh_id].name
            relaid = xatlas_layout([(mesh_id, scene.meshes[mesh_id])], settings)
            relaid.warnings = layout.warnings + [
                f"mesh {name!r} has overlapping second UVs ({overlap} texels): re-unwrapping it"]
            relaid = replace(relaid, seconds=layout.seconds)
            atlas = rasterize(rt, scene, relaid)
        atlases.append(atlas)
    return atlases
