"""The sky's openings: where the environment reaches into a scene (a window, a door, a skylight),
found by a survey, so that lit-surface samples (gi.bake.lit) can aim at them too.

Indoors the sky is seen through a few openings that the gather's directions find by chance,
as they find a sun patch. The openings have no geometry, but every ray that reaches the sky
leaves the scene's box (its triangles' bounds) through one of its faces: SURVEY_RAYS cosine
rays from up to SURVEY_TEXELS texels mark the cells (CELLS x CELLS a face) they leave through,
and those cells' neighbours (dilated_mean), and each such cell becomes a target of the
lit-surface samples: a point uniform over it, seen along a ray that must reach the sky, of
radiance the environment's there. Its power is the mean luminance of the sky the survey saw
through it times its area, the same units as a surface's B x area, so that one cdf draws
both. The cosine directions that miss take their MIS weight against them from the cell they
leave through (kernels/gather.cl's opening_pdf), so that the cells need not be exact: any
distribution is unbiased, a good one lowers the noise.
Only where the sky's power is concentrated in a few cells (gi.bake.lit.MIN_CONCENTRATION):
outdoors it leaves through every face and the directions alone see it best.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gi.core.color import LUMINANCE
from gi.envmap.environment import environment_radiance
from gi.scene.model import Environment
from gi.trace.bvh import trace

CELLS = 64  # a face of the scene's box, CELLS x CELLS (kernels/gather.cl's Openings.g)
SURVEY_TEXELS = 20_000  # texels the survey leaves from, at most (evenly spread)
SURVEY_RAYS = 32  # cosine rays a texel
BOX_MARGIN = 1e-4  # of the scene's size, the box beyond its triangles' bounds


@dataclass
class Openings:
    """The cells of the scene's box the sky was seen through."""

    lo: np.ndarray  # (3,) the box
    hi: np.ndarray  # (3,)
    cell: np.ndarray  # (K,) uint32 the cells, ((2 axis + upper) CELLS + a) CELLS + b
    power: np.ndarray  # (K,) mean sky luminance seen through each, times its area
    area: np.ndarray  # (K,) their areas
    box_area: float  # of the box's whole surface

    def box(self) -> np.ndarray:
        """(7,) float32: lo, hi and CELLS, as the kernels read them."""
        return np.r_[self.lo, self.hi, CELLS].astype(np.float32)


def face_axes(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two axes a face of normal axis k runs along (kernels/gather.cl's face_axis_a/b)."""
    return np.where(k == 0, 1, 0), np.where(k == 2, 1, 2)


def exit_cells(lo: np.ndarray, hi: np.ndarray, org: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(R,) the cell each ray from `org` inside the box along `d` leaves it through, as
    kernels/gather.cl's box_exit numbers it."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d > 0, (hi - org) / d, np.where(d < 0, (lo - org) / d, np.inf))
    k = np.argmin(t, axis=1)
    rows = np.arange(len(d))
    q = org + t[rows, k][:, None] * d
    upper = d[rows, k] > 0
    ka, kb = face_axes(k)
    a = np.clip(((q[rows, ka] - lo[ka]) / (hi - lo)[ka] * CELLS).astype(int), 0, CELLS - 1)
    b = np.clip(((q[rows, kb] - lo[kb]) / (hi - lo)[kb] * CELLS).astype(int), 0, CELLS - 1)
    return (((2 * k + upper) * CELLS + a) * CELLS + b).astype(np.uint32)


def cell_areas(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(6 CELLS^2,) the area of every cell of the box."""
    size = hi - lo
    k = np.arange(6) // 2
    ka, kb = face_axes(k)
    face = size[ka] * size[kb] / CELLS ** 2
    return np.repeat(face, CELLS * CELLS)


def dilated_mean(cells: np.ndarray, value: np.ndarray) -> np.ndarray:
    """(6 CELLS^2,) the mean `value` of the rays through each cell, and in a cell no ray
    crossed, that of its seen neighbours on the face: a survey of a few rays a cell leaves
    gaps (a quarter of a skylight's cells at 10 rays a cell), which the lit samples would never
    draw, and the opening's rim, where a cell is seen only in part."""
    n = 6 * CELLS * CELLS
    total = np.bincount(cells, value, minlength=n).reshape(6, CELLS, CELLS)
    count = np.bincount(cells, minlength=n).reshape(6, CELLS, CELLS).astype(float)
    mean = np.divide(total, count, out=np.zeros_like(total), where=count > 0)
    seen = (count > 0).astype(float)
    around, seen_around = np.zeros_like(mean), np.zeros_like(mean)
    padded, padded_seen = (np.pad(a, ((0, 0), (1, 1), (1, 1))) for a in (mean, seen))
    for da in (-1, 0, 1):
        for db in (-1, 0, 1):
            window = np.s_[:, 1 + da:1 + da + CELLS, 1 + db:1 + db + CELLS]
            around += padded[window]
            seen_around += padded_seen[window]
    fill = np.divide(around, seen_around, out=np.zeros_like(around), where=seen_around > 0)
    return np.where(count > 0, mean, fill).ravel()


def cosine_directions(normal: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """(T, count, 3) cosine-distributed directions about each unit normal."""
    u = rng.random((len(normal), count, 2))
    r, phi = np.sqrt(u[..., 0]), 2 * np.pi * u[..., 1]
    helper = np.where(np.abs(normal[:, :1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t = np.cross(helper, normal)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(normal, t)
    z = np.sqrt(np.maximum(1 - r * r, 0))
    return ((r * np.cos(phi))[..., None] * t[:, None] + (r * np.sin(phi))[..., None] * b[:, None]
            + z[..., None] * normal[:, None])


def survey_texels(texels: int, rejected: np.ndarray | None) -> np.ndarray:
    """The texels the survey leaves from: of `texels`, none of `rejected`, at most
    SURVEY_TEXELS evenly spread."""
    index = np.arange(texels) if rejected is None else np.nonzero(~rejected)[0]
    return index[::max(1, -(-len(index) // SURVEY_TEXELS))]


def survey_rays(texels: int, rejected: np.ndarray | None, environment: Environment) -> int:
    """The rays sky_openings casts from `texels` texels, none of `rejected` (none under a
    black sky)."""
    return 0 if environment.is_black else len(survey_texels(texels, rejected)) * SURVEY_RAYS


def sky_openings(rt, bvh, samples, tri_pos: np.ndarray, environment: Environment, eps: float,
                 seed: int,
                 rejected: np.ndarray | None = None) -> Openings | None:
    """The cells the sky is seen through from the texels (none of `rejected`), by the survey;
    None where no ray reached the sky (or it is black)."""
    if environment.is_black:
        return None
    pos = np.asarray(tri_pos, np.float64).reshape(-1, 3)
    # every ray origin (eps off its surface) inside the box
    margin = max(BOX_MARGIN * float((pos.max(0) - pos.min(0)).max()), 4.0 * eps, 1e-30)
    lo, hi = pos.min(0) - margin, pos.max(0) + margin
    index = survey_texels(len(samples.texel), rejected)
    normal = samples.normal[index].astype(np.float64)
    org = samples.position[index] + eps * samples.geo_normal[index].astype(np.float64)
    d = cosine_directions(normal, SURVEY_RAYS, np.random.default_rng(seed)).reshape(-1, 3)
    org = np.repeat(org, SURVEY_RAYS, axis=0)
    hits = trace(rt, bvh, org, d)
    miss = hits.triangle < 0
    if not miss.any():
        return None
    cells = exit_cells(lo, hi, org[miss], d[miss])
    sky = np.maximum(environment_radiance(environment, d[miss]) @ LUMINANCE, 0.0)
    mean = dilated_mean(cells, sky)
    seen = np.nonzero(mean > 0)[0]
    areas = cell_areas(lo, hi)
    power = mean[seen] * areas[seen]
    keep = power > 0
    if not keep.any():
        return None
    return Openings(lo, hi, seen[keep].astype(np.uint32), power[keep], areas[seen][keep],
                    float(areas.sum()))
