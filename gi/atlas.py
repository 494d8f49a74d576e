"""The lightmap atlas (paper §6.1): per-texel surface samples, rasterised by a kernel.

For each `AtlasLayout` (gi.atlas_uv) the kernels/atlas.cl passes give every texel a triangle
(deterministically, the one covering most of it), a sample point on that triangle, its
position, unit shading normal, albedo and emission, and the texel's coverage. Textured
materials are sampled here, on the host, at the interpolated texture coordinates.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pyopencl as cl

from .atlas_uv import AtlasLayout
from .errors import GiError
from .runtime import Runtime, check_allocation, device_buffer, get_program, to_device
from .scene import Scene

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
    check_allocation(rt, need, "--texel-density or --resolution")
    pos, nrm, mat = triangle_arrays(scene, layout)
    table = np.stack([np.stack([m.albedo, m.emission]) for m in scene.materials]).astype(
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
    _apply_textures(scene, atlas)
    atlas.seconds = time.perf_counter() - t0
    return atlas


def _apply_textures(scene: Scene, atlas: Atlas) -> None:
    """Multiply albedo/emission by their textures at each sample's texture coordinates."""
    layout = atlas.layout
    filled = np.nonzero(atlas.mask)
    if not len(filled[0]):
        return
    tri = atlas.triangle[filled]
    mesh_of = layout.mesh_ids[tri]
    for mesh_id in np.unique(mesh_of):
        mesh = scene.meshes[mesh_id]
        mat = scene.materials[mesh.material]
        if mesh.uv0 is None or (mat.albedo_texture is None and mat.emission_texture is None):
            continue
        sel = mesh_of == mesh_id
        corners = mesh.uv0[mesh.faces[layout.face_ids[tri[sel]]]]  # (n, 3, 2)
        st = np.einsum("nk,nkc->nc", atlas.bary[filled][sel].astype(float), corners)
        rows, cols = filled[0][sel], filled[1][sel]
        for texture, plane in ((mat.albedo_texture, atlas.albedo),
                               (mat.emission_texture, atlas.emission)):
            if texture is not None:
                plane[rows, cols] *= sample_bilinear(texture, st)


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
