"""The directly lit surfaces as lights of the gather (kernels/gather.cl's lit_trace).

A wall's indirect light comes mostly from a few bright patches: the floor where the sun falls,
the ceiling above a lamp. Cosine-weighted directions find a small patch by chance, and its
light then arrives as blotches a few gather points wide. Lit-surface samples aim at it: each
texel also draws points of the surfaces in proportion to the power they send after direct
light, P_t ∝ luminance(B_1) A_t with B_1 = rho E_direct / pi, and sees each along a shadow
ray. The two strategies are combined by multiple importance sampling (the power heuristic, as
gi.bake.mis does for emitters), so that near and large surfaces stay with the directions and
far, small and bright ones go to the lit samples. The weights and pdfs are fixed once traced;
every bounce reads B through them (the first bounce's power steers all, which stays unbiased).

A target is a texel: a point drawn uniformly over its footprint (its square of the atlas on
its triangle, gi.bake.footprint; nothing where the point falls off the triangle), of pdf
P_t / A_t over that triangle's part of the square, A_t the world area of the whole square.
A direction that hits the same triangle in the same texel takes that pdf for its weight.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from gi.bake.footprint import MIN_UV_AREA, triangle_frames
from gi.bake.openings import CELLS, Openings
from gi.core.color import LUMINANCE

if TYPE_CHECKING:  # gi.bake.settings imports the gather, which imports this
    from gi.atlas.raster import Atlas
    from gi.bake.plan import Plan
    from gi.bake.samples import Samples
    from gi.bake.settings import BakeSettings

LIT_SHARE = 4  # by default a texel draws one lit-surface sample per this many directions
# the least power concentration (concentration()) that calls for lit-surface samples. Where
# every surface sends about the same power per area (a closed glowing box: 1.0) the directions
# alone see it best and lit samples add noise (its worst texel 0.6% -> 1.4% off); the Cornell
# box (4.1) looks the same with them (FLIP 0.0039) for 17% more time; the builtin room (38)
# looks better (FLIP -7%, mean error -15%) for about the same time (docs/bench-flip.md)
MIN_CONCENTRATION = 8.0


@dataclass
class LitSurfaces:
    """What lit-surface samples are drawn from: T target texels with power, then K cells of
    the sky's openings (the cdf's and the pdf's last K entries)."""

    cdf: np.ndarray  # (T + K,) float32 cumulative power, ending at 1
    texel: np.ndarray  # (T,) uint32 their atlas texels (where B is read)
    triangle: np.ndarray  # (T,) int32 the triangle their points lie on
    normal: np.ndarray  # (T, 3) float32 its face normal, on the texel's side
    two_sided: np.ndarray  # (T,) uint8
    pdf: np.ndarray  # (T + K,) float32 P_t / A_t: the area pdf of a target's points
    pdf_atlas: np.ndarray  # (H * W,) float32 the same over the atlas (0 where no target)
    tri_atlas: np.ndarray  # (H * W,) int32 the triangle over the atlas (-1 where none)
    frames: np.ndarray  # (F, 16) float32 the footprints' maps (gi.bake.footprint)
    concentration: float  # of the power over the surfaces (concentration())
    # the sky's openings (gi.bake.openings): targets T and on are cells cell_of of the
    # scene's box (7 floats: lo, hi, cells a side), of area pdf cell_pdf (each cell of it)
    cell_of: np.ndarray = field(default_factory=lambda: np.zeros(1, np.uint32))
    cell_pdf: np.ndarray = field(default_factory=lambda: np.zeros(1, np.float32))
    box: np.ndarray = field(default_factory=lambda: np.zeros(7, np.float32))
    sky_concentration: float | None = None  # None: no openings drawn

    @property
    def count(self) -> int:
        return len(self.cdf)

    @property
    def texels(self) -> int:
        """T: where the cells' targets begin."""
        return len(self.texel)


def lit_samples_per_texel(settings: BakeSettings, plan: Plan, lights: int, sky: bool) -> int:
    """Lit-surface samples each texel draws: BakeSettings.lit_samples, or by default one per
    LIT_SHARE gather directions; none without a traced gather, or with nothing to aim at (no
    `lights` or area lights to light a surface, no `sky` to see through an opening)."""
    if not (plan.gather and (lights or plan.area_lights or sky)
            and settings.visibility == "rays"):
        return 0
    requested = settings.lit_samples
    return settings.directions // LIT_SHARE if requested is None else requested


def square_areas(atlas: Atlas, samples: Samples, tri_pos: np.ndarray) -> np.ndarray:
    """(T,) world area of each texel's whole square on its triangle's plane (0 where the
    triangle has no UV area)."""
    uv = atlas.layout.uv.astype(np.float64)
    pos = np.asarray(tri_pos, np.float64)
    world = np.linalg.norm(np.cross(pos[:, 1] - pos[:, 0], pos[:, 2] - pos[:, 0]), axis=1)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    texels = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    per_texel = np.where(texels > MIN_UV_AREA, world / np.maximum(texels, MIN_UV_AREA), 0.0)
    return per_texel[atlas.triangle.ravel()[samples.texel]]


def concentration(power: np.ndarray, area: np.ndarray) -> float:
    """How much brighter per area than the mean the power of a typical watt's surface is:
    sum(A) sum(P^2 / A) / sum(P)^2, 1 where power is spread in proportion to area, and the
    inverse of the lit fraction of the area where a patch of it alone is lit (the builtin room's
    sun patch: 38; the Cornell box under its lamp: 4.1)."""
    lit = area > 0
    total = power[lit].sum()
    if total <= 0:
        return 0.0
    return float(area[lit].sum() * np.sum(power[lit] ** 2 / area[lit]) / total ** 2)


def morton(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The Z-order index of integer points (x, y < 2^16): the cdf lists targets in it, so that
    a stratum of it is a compact patch of the atlas or of a face, not a run along a row."""
    def spread(v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, np.uint64) & 0xFFFF
        v = (v | (v << 8)) & 0x00FF00FF
        v = (v | (v << 4)) & 0x0F0F0F0F
        v = (v | (v << 2)) & 0x33333333
        return (v | (v << 1)) & 0x55555555
    return spread(x) | (spread(y) << np.uint64(1))


def sky_targets(openings: Openings | None) -> tuple[Openings | None, float | None]:
    """The openings' cells in Z-order a face, where the sky's power is concentrated over the
    scene box's surface (the cells it was not seen through send nothing), else None; and that
    concentration (None: no openings)."""
    if openings is None:
        return None, None
    c = concentration(np.r_[openings.power, 0.0],
                      np.r_[openings.area, openings.box_area - openings.area.sum()])
    if c < MIN_CONCENTRATION:
        return None, c
    g = CELLS * CELLS
    face, ab = openings.cell // g, openings.cell % g
    order = np.lexsort((morton(ab // CELLS, ab % CELLS), face))
    return replace(openings, cell=openings.cell[order], power=openings.power[order],
                   area=openings.area[order]), c


def lit_surfaces(atlas: Atlas, samples: Samples, e_direct: np.ndarray, tri_pos: np.ndarray,
                 two_sided: np.ndarray, rejected: np.ndarray | None = None,
                 openings: Openings | None = None) -> LitSurfaces | None:
    """The targets of lit-surface samples: every texel whose B_1 = rho E_direct / pi sends
    power (luminance x its covered area; none the leak guard `rejected`), in Z-order over the
    atlas, and the cells of the sky's `openings`, each kind only where its power is
    concentrated (MIN_CONCENTRATION); None where neither is. `two_sided` (F,): per triangle."""
    square = square_areas(atlas, samples, tri_pos)
    covered = square * atlas.coverage.ravel()[samples.texel]
    power = (samples.albedo @ LUMINANCE) * np.maximum(e_direct @ LUMINANCE, 0.0) * covered
    if rejected is not None:
        power = np.where(rejected, 0.0, power)
    power = np.where(np.isfinite(power), power, 0.0)
    c = concentration(power, covered)
    keep = np.nonzero(power > 0)[0] if c >= MIN_CONCENTRATION else np.zeros(0, int)
    h, w = atlas.layout.height, atlas.layout.width
    keep = keep[np.argsort(morton(samples.texel[keep] % w, samples.texel[keep] // w),
                           kind="stable")]
    sky, c_sky = sky_targets(openings)
    if len(keep) == 0 and sky is None:
        return None
    # one cdf over the texels, then the cells: each target's probability is what the float32
    # cdf draws, and a target it cannot draw goes
    cells_power, cells_area = (sky.power, sky.area) if sky else (np.zeros(0), np.zeros(0))
    cdf = np.cumsum(np.r_[power[keep], cells_power], dtype=np.float64)
    cdf = (cdf / cdf[-1]).astype(np.float32)
    cdf[-1] = 1.0
    share = np.diff(cdf.astype(np.float64), prepend=0.0)
    drawn = share > 0
    tex_drawn, cell_drawn = drawn[:len(keep)], drawn[len(keep):]
    keep, cdf = keep[tex_drawn], cdf[drawn]
    n_tex = len(keep)
    pdf = share[drawn] / np.r_[square[keep], cells_area[cell_drawn]]
    tri = atlas.triangle.ravel()[samples.texel[keep]].astype(np.int32)
    texel = samples.texel[keep].astype(np.uint32)
    pdf_atlas = np.zeros(h * w, np.float32)
    pdf_atlas[texel] = pdf[:n_tex]
    tri_atlas = np.full(h * w, -1, np.int32)
    tri_atlas[texel] = tri
    out = LitSurfaces(cdf, texel, tri, samples.geo_normal[keep].astype(np.float32),
                      np.ascontiguousarray(two_sided[tri], np.uint8), pdf.astype(np.float32),
                      pdf_atlas, tri_atlas, triangle_frames(atlas.layout.uv, tri_pos), c,
                      sky_concentration=c_sky)
    if sky:
        cells = sky.cell[cell_drawn].astype(np.uint32)
        out.cell_of = cells
        out.cell_pdf = np.zeros(6 * CELLS * CELLS, np.float32)
        out.cell_pdf[cells] = pdf[n_tex:]
        out.box = sky.box()
    return out
