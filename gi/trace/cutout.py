"""Cut-outs: holes in every visibility test (kernels/cutout.cl), from the materials' alpha.

glTF's alphaMode MASK (a hole where alpha < alphaCutoff) and BLEND (1 - alpha of the light goes
through, decided ray by ray), OBJ's `d` / `map_d` (BLEND); alpha = the material's factor x its
alpha texture at the triangle's texture coordinates (TEXCOORD_0), nearest texel with
wrap-around. Shadow rays, the gather, the leak guard's survey and the probes all trace through
them; shadow maps (§6.2) and depth separation (§6.3) rasterise every triangle solid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gi.scene.model import Scene

MODES = {"MASK": 1, "BLEND": 2}  # kernels/cutout.cl's CUT_MASK, CUT_BLEND


@dataclass
class Cutouts:
    """The arrays kernels/cutout.cl reads (empty where the scene has no cut-out)."""

    tri_texture: np.ndarray  # (F,) int32: each triangle's cut-out texture, -1 where opaque
    tri_uv: np.ndarray  # (F, 6) float32: its corners' texture coordinates
    texels: np.ndarray  # (N,) float32: every texture's alphas, one after another
    info: np.ndarray  # (K, 4) int32: first texel, width, height, mode
    cutoff: np.ndarray  # (K,) float32: MASK's alphaCutoff

    @property
    def count(self) -> int:
        return int((self.tri_texture >= 0).sum())


def no_cutouts(triangles: int) -> Cutouts:
    return Cutouts(np.full(triangles, -1, np.int32), np.zeros((triangles, 6), np.float32),
                   np.ones(1, np.float32), np.zeros((1, 4), np.int32), np.zeros(1, np.float32))


def scene_cutouts(scene: Scene, mesh_ids: np.ndarray, face_ids: np.ndarray) -> Cutouts:
    """The cut-outs of the triangles `face_ids` of meshes `mesh_ids` (a layout's order)."""
    out = no_cutouts(len(face_ids))
    textures: dict[int, int] = {}
    texels, info, cutoff = [], [], []
    for mesh_id in np.unique(mesh_ids):
        mesh = scene.meshes[mesh_id]
        mat = scene.materials[mesh.material]
        if mat.alpha_mode not in MODES:
            continue
        if mesh.material not in textures:
            alpha = np.full((1, 1), mat.alpha, np.float32) if mat.alpha_texture is None \
                else (mat.alpha * mat.alpha_texture).astype(np.float32)
            textures[mesh.material] = len(info)
            info.append([sum(len(t) for t in texels), alpha.shape[1], alpha.shape[0],
                         MODES[mat.alpha_mode]])
            texels.append(alpha.ravel())
            cutoff.append(mat.alpha_cutoff)
        sel = mesh_ids == mesh_id
        out.tri_texture[sel] = textures[mesh.material]
        if mesh.uv0 is not None:
            out.tri_uv[sel] = mesh.uv0[mesh.faces[face_ids[sel]]].reshape(-1, 6)
    if info:
        out.texels = np.concatenate(texels).astype(np.float32)
        out.info = np.asarray(info, np.int32)
        out.cutoff = np.asarray(cutoff, np.float32)
    return out
