"""Indirect light where it varies: the gather at a sparse set of texels, interpolated between
them edge-aware (irradiance caching in texel space).

Indirect irradiance is smooth except near contacts, creases and chart borders, so the gather
(gi.bake.gather) need not run at every texel. The gather points are the texels of a lattice of
spacing s in the atlas, refined where the geometry says E may change faster, and every other
texel takes the bilinear blend of the four lattice points of its cell:

    E(t) = E_lights(t) + sum_k w_k G(g_k),   w_k = bilinear weights, renormalised over the
                                             corners that may stand in for t

where G is the gather's part of E at a gather point. A corner g may stand in for texel t when
they lie on the same chart (never across a chart border, so never across a wall), their normals
agree (n_t . n_g >= COS_NORMAL), and their distance is within Ward's radius (Ward, Rubinstein and
Clear 1988, the translational term of their error bound: irradiance changes by about
|x_t - x_g| / R over a distance, R the harmonic mean distance of what the texel sees, so keeping
|x_t - x_g| <= A R holds that first-order change to A): |x_t - x_g| <= WARD_A min(R_t, R_g). A
cell blends only where every corner that weighs in stands in: one that fails the test, lies
on another chart or outside the atlas, splits it, and the texel tries the lattice of spacing
s/2, then s/4, down to 1 (the texel is a gather point itself). So near a contact (R small)
every texel is gathered, on an open wall one in s^2, and along a chart's border the cells
shrink to spacing 2: a bilinear blend over all four corners reproduces a linear E, while one
renormalised over the corners present extrapolates E flat across up to s - 1 texels. A cell
of spacing 2 may still renormalise (a missing or other chart's corner dropped, one texel of
extrapolation) where its standing corners hold MIN_COVER of the weight and none of the
texel's own chart fails. Measured on builtin:cornell 512² at defaults, two seeds: the flat
extrapolation from spacing 4 was the largest error of the border texels, a 1.9% rms part
common to both seeds, three times their noise; cells shrunk to the border, to 2 (this rule)
or to 1: FLIP 0.0033 -> 0.0032 or 0.0031 for 6% or 14% more points; builtin:room 512²
(3 bounces): 0.0253 -> 0.0238 or 0.0245 for 7% or 16% more (a border texel gathered alone
is noisier than a blend of two).

Where the lattice refines, a texel also adds what the finer points inside its cell know
beyond its own cell's corners (`gi.bake.surplus`, hierarchical-basis interpolation), so the
blend does not step where two spacings meet.

After the bounces the last gather's points are shrunk toward their neighbours where that lowers
their expected squared error (`Interpolation.shrink`): G' = G + a (S G - G), S the local
linear fit under a 5 x 5 binomial (gi.bake.smoothing) over the neighbours on the point's own
lattice that pass the same test as a blend's corners (so never across a chart, a crease or a
contact), a = n / (n + b^2) from the noise n it takes away (the pilot's calibrated variance,
gi.bake.calibrate) and the bias b^2 it may bring (the squared difference less its noise,
pooled over the neighbours). The blotches
a point's noise makes over its cells are what the eye sees of the sparse gather: on
builtin:room 512² (256 directions, 3 bounces) this took the mean texel error from 4.5% to 3.8%
and FLIP from 0.053 to 0.046 at the same time (3 x 3 then), and where the directions are many
the points keep their own (docs/bench-flip.md).

Direct light stays at full resolution: only the gather is interpolated, which here includes
what the gather carries of the environment and (by MIS) of emitters.

The noise of an interpolated texel is sum_k w_k^2 Var G'(g_k) with w the blend's weights and
the shrinkage's together (independent gather points); its bias is estimated by leaving points
out (`interpolation_bias`), plus the shrinkage's own a^2 b^2.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from gi.atlas.raster import Atlas
from gi.bake.bounces import Bounced
from gi.bake.lattice import standing_corners
from gi.bake.lit import LitSurfaces
from gi.bake.passes import BakeJob, Direct, Gathered, Passes, Progress
from gi.bake.record import Record
from gi.bake.samples import Samples
from gi.bake.smoothing import point_smoothing
from gi.bake.surplus import level_surplus
from gi.core.color import LUMINANCE

if TYPE_CHECKING:  # scipy is imported where used (gi.cli.bake preloads it beside the bake)
    from scipy.sparse import csr_matrix

MAX_SPACING = 16
# auto: a lattice of about 128 cells across the atlas's side, at most one gather in 8 x 8
# texels. Measured on builtin:room and builtin:cornell at equal rays (3 seeds each, FLIP and
# mean error against 1024 directions at every texel, docs/bench-flip.md): room 512² at spacing
# 4 and 256 directions against spacing 8 and 288 (the same 8.2 M rays): FLIP 0.0405 against
# 0.0424, error 1.61% against 1.70%; Cornell 512² at 4 and 256 against 8 and 328: FLIP 0.0041
# against 0.0047; room 256² at 2 and 256 against 4 and 320: 0.0428 against 0.0438. (64 cells
# before: where geometry refines the lattice anyway, a finer base costs few points, +13% on
# room 512², and halves the blotches of the open walls.)
AUTO_CELLS = 128
AUTO_MAX = 8


def lattice_spacing(chosen: int | str, width: int, height: int) -> int:
    """The lattice spacing of `chosen` (BakeSettings.indirect_spacing) for a width x height
    atlas. auto: the largest power of two <= side / AUTO_CELLS, at most AUTO_MAX, so a small
    atlas (whose charts are a few cells wide, and whose gather is cheap) gathers every texel."""
    if chosen != "auto":
        return int(chosen)
    s = 1
    while 2 * s <= min(AUTO_MAX, max(width, height) // AUTO_CELLS):
        s *= 2
    return s


@dataclass
class Interpolation:
    """Which texels are gathered and how the others blend them."""

    points: np.ndarray  # (G,) sorted texel-sample indices of the gather points
    corner: np.ndarray  # (T, 4) index into `points`, -1 for no corner
    weight: np.ndarray  # (T, 4) float64, each row sums to 1
    level: np.ndarray  # (T,) the lattice spacing each texel was interpolated at (1: gathered)

    # (G, G) the local linear filter over each point's neighbours that may stand in for it,
    # and the binomial over them that pools the shrinkage's bias estimate
    # (gi.bake.smoothing); None: the points' gathers are blended as they are
    smooth: csr_matrix | None = None
    pool: csr_matrix | None = None
    # (T, G) what each texel adds from the points of finer lattices inside its cell
    # (level_surplus); None: its cell's corners alone
    surplus: csr_matrix | None = None

    @cached_property
    def _blend(self) -> csr_matrix:
        """(T, G) the weights as a sparse matrix: a blend is one product (per bounce, it was
        a tenth of a default bake's time as a gather of (T, 4) rows)."""
        from scipy.sparse import csr_matrix

        t = np.nonzero(self.corner >= 0)
        base = csr_matrix((self.weight[t], (t[0], self.corner[t])),
                          shape=(len(self.corner), len(self.points)))
        return base if self.surplus is None else (base + self.surplus).tocsr()

    def expand(self, at_points: np.ndarray) -> np.ndarray:
        """(T, ...) the blend of per-point values (G, ...) at every texel."""
        flat = at_points.reshape(len(at_points), -1)
        out = self._blend @ flat
        return out.reshape((len(self.corner),) + at_points.shape[1:]).astype(at_points.dtype)

    def expand_variance(self, var_points: np.ndarray) -> np.ndarray:
        """(T,) sum_k w_k^2 Var(g_k): the noise of the blend of independent points."""
        return self._blend_squared @ var_points

    @cached_property
    def _blend_squared(self) -> csr_matrix:
        return self._blend.power(2)

    def shrink(self, gather: np.ndarray, var: np.ndarray, calibration: float = 1.0
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The points' gathers G (G, 3) each moved toward its neighbours' smoothing S G as far
        as that lowers its expected squared error: G' = G + a (S G - G) with a = n / (n + b^2),
        n = Var G - Var (S G) the noise it takes away and b^2 = (S G - G)^2 less that
        difference's own noise, the bias it may bring, pooled over the neighbours (luminance,
        from this very gather, the variance estimates `var` times their `calibration`,
        gi.bake.calibrate: a point with plenty of directions, or on a gradient, keeps its
        own). Returns (every texel's change of E, of the blend of G' less that of G (T, 3);
        the blend's variance (T,), the points' correlations through the shrinkage included;
        each texel's squared bias estimate, the blend of the points' a^2 b^2, b^2's upper
        estimate there)."""
        from scipy.sparse import csr_matrix, identity

        if self.smooth is None:
            zero = np.zeros(len(self.corner))
            return np.zeros((len(self.corner), 3), np.float32), self.expand_variance(var), zero
        s, eye = self.smooth, identity(len(self.points), format="csr")
        g = gather @ LUMINANCE
        off = s - eye
        true_var = calibration * var
        noise = np.maximum(true_var - s.power(2) @ true_var, 0.0)
        # pooled by the binomial over the neighbourhood S spans (`pool`, never negative):
        # one point's estimate is as noisy as the noise it weighs against, and a bias is a
        # smooth field. Clipped at 0 once pooled, not point by point: each point's estimate
        # is unbiased, its positive part is not (E max(X, 0) > b^2 where b^2 ~ 0, which held
        # back the shrinkage where there was nothing to fear). Measured at defaults, FLIP
        # against the converged references, whole commands: builtin:room 512² (3 bounces)
        # 0.0232 -> 0.0226, mean error 1.48% -> 1.43%; the Cornell box 0.00291 -> 0.00290.
        # The error estimate keeps the positive parts' pool, an upper estimate of b^2: with
        # the unbiased one there too, the Cornell box 256² at 512 directions read inside_95
        # 0.913 (0.942 before), under the error where the smoothing's bias is real; with the
        # upper one 0.944 (and 0.966 at 512², the room 0.979)
        excess = (off @ g) ** 2 - off.power(2) @ true_var
        # pooled twice, over the neighbours' neighbours (a smooth field, its estimate the less
        # noisy): room 0.0226 -> 0.0224 (seed 7: 0.0231 -> 0.0230, 256 directions 0.0276 ->
        # 0.0273), the Cornell box 0.00290 -> 0.00288
        bias2 = np.maximum(self.pool @ (self.pool @ excess), 0.0)
        a = np.where(noise > 0, noise / np.maximum(noise + bias2, 1e-300), 0.0)
        m = (eye + csr_matrix(off.multiply(a[:, None]))).tocsr()
        change = self.expand((m @ gather.astype(np.float64) - gather).astype(np.float32))
        blend = (self._blend @ m).tocsr()
        bias2_upper = self.pool @ np.maximum(excess, 0.0)
        return change, blend.power(2) @ var, self._blend @ (a ** 2 * bias2_upper)


def interpolation(shape: tuple[int, int], texel: np.ndarray, chart: np.ndarray,
                  position: np.ndarray, normal: np.ndarray, radius: np.ndarray,
                  spacing: int, cap: np.ndarray | None = None) -> Interpolation:
    """The gather points and blend weights of T texels (flat atlas indices `texel`, their
    `chart`, position, shading normal and harmonic distance `radius`) at lattice `spacing` (a
    power of two; 1: every texel is gathered); `cap` (T,): the coarsest spacing each texel
    may blend at."""
    h, w = shape
    count = len(texel)
    index = np.full(h * w, -1, np.int64)
    index[texel] = np.arange(count)
    x, y = texel % w, texel // w
    corner = np.full((count, 4), -1, np.int64)
    weight = np.zeros((count, 4))
    level = np.ones(count, np.int32)
    todo = np.arange(count)
    s = spacing
    while s > 1 and len(todo):
        c, bw, ok, keep = standing_corners(x[todo], y[todo], s, index, shape, todo, chart,
                                           position, normal, radius)
        if cap is not None:
            keep &= cap[todo] >= s
        wk = np.where(ok, bw, 0.0)[keep]
        rows = todo[keep]
        corner[rows] = np.where(ok[keep], c[keep], -1)
        weight[rows] = wk / wk.sum(axis=1, keepdims=True)
        level[rows] = s
        todo = todo[~keep]
        s //= 2
    corner[todo, 0] = todo  # gathered where it is: a point of its own
    weight[todo, 0] = 1.0
    level[(weight.max(axis=1) == 1.0) & (corner[np.arange(count), weight.argmax(axis=1)]
                                         == np.arange(count))] = 1  # a lattice point: gathered
    points = np.unique(corner[corner >= 0])
    remap = np.full(count, -1, np.int64)
    remap[points] = np.arange(len(points))
    corner = np.where(corner >= 0, remap[np.maximum(corner, 0)], -1)
    return Interpolation(points, corner, weight, level)


def atlas_interpolation(atlas: Atlas, samples: Samples, radius: np.ndarray,
                        spacing: int) -> Interpolation:
    """`interpolation` of an atlas's texel samples."""
    chart = texel_charts(atlas, samples)
    geometry = (atlas.mask.shape, samples.texel, chart, samples.position, samples.normal,
                radius, spacing)
    interp = interpolation(*geometry)
    if spacing == 1:
        return interp
    smooth, pool = point_smoothing(interp.points, *geometry)
    return replace(interp, surplus=level_surplus(interp.points, interp.level, *geometry),
                   smooth=smooth, pool=pool)


def atlas_interpolation_bias(interp: Interpolation, atlas: Atlas, samples: Samples,
                             radius: np.ndarray, gather: np.ndarray,
                             var: np.ndarray) -> np.ndarray:
    """`interpolation_bias` of an atlas's texel samples."""
    return interpolation_bias(interp, atlas.mask.shape, samples.texel,
                              texel_charts(atlas, samples), samples.position, samples.normal,
                              radius, gather, var)


def interpolation_bias(interp: Interpolation, shape: tuple[int, int], texel: np.ndarray,
                       chart: np.ndarray, position: np.ndarray, normal: np.ndarray,
                       radius: np.ndarray, gather: np.ndarray, var: np.ndarray) -> np.ndarray:
    """(T,) an estimate of each interpolated texel's squared bias (luminance): leave points out.

    A gather point g on the lattice of spacing L but not on that of 2L is predicted from the
    2L lattice's points as if it were interpolated there; (G(g) - prediction)^2, less the two
    estimates' own noise, measures the bias of interpolating over 2L. Texels interpolated at
    spacing L take the mean of that over the left-out points of their level within 2L, times
    1/4 (the level's mean where none is that near; where a level has no point to leave out,
    4 x the finer level's): the first-order
    model (bias proportional to the spacing), which overstates a smooth E's second-order bias
    and is right at a kink. Gathered texels have none."""
    from scipy.ndimage import uniform_filter

    h, w = shape
    g_lum = gather @ LUMINANCE
    tex_pts = interp.points
    xg, yg = texel[tex_pts] % w, texel[tex_pts] // w
    index = np.full(h * w, -1, np.int64)  # the atlas's map to samples, gather points only
    index[texel[tex_pts]] = tex_pts
    point_of = np.full(len(texel), -1, np.int64)
    point_of[tex_pts] = np.arange(len(tex_pts))
    out = np.zeros(len(texel))
    finer = 0.0  # the last level's mean squared bias
    for s in range(2, int(interp.level.max()) + 1):
        if s & (s - 1):
            continue
        on = (xg % s == 0) & (yg % s == 0) & ((xg % (2 * s) != 0) | (yg % (2 * s) != 0))
        pts = np.nonzero(on)[0]
        mine = interp.level == s
        if not len(pts):  # no point to leave out: the finer level's, at twice the spacing
            out[mine] = finer * 4.0
            finer *= 4.0
            continue
        c, bw, ok, usable = standing_corners(xg[pts], yg[pts], 2 * s, index, shape,
                                             tex_pts[pts], chart, position, normal, radius)
        if not usable.any():
            out[mine] = finer * 4.0
            finer *= 4.0
            continue
        wk = np.where(ok, bw, 0.0)[usable]
        wk /= wk.sum(axis=1, keepdims=True)
        cu = point_of[np.maximum(c[usable], 0)]
        pred = (wk * g_lum[cu]).sum(axis=1)
        noise = var[pts[usable]] + (wk ** 2 * var[cu]).sum(axis=1)
        bias2 = np.maximum((g_lum[pts[usable]] - pred) ** 2 - noise, 0.0)
        # each texel of this level: the mean over the left-out points within 2s of it (the
        # bias is local: a contact, a light's edge), the level's mean where there is none
        at = tex_pts[pts[usable]]
        total, hits = np.zeros(h * w), np.zeros(h * w)
        total[texel[at]], hits[texel[at]] = bias2, 1.0
        size = 4 * s + 1
        total = uniform_filter(total.reshape(h, w), size, mode="constant").ravel()
        hits = uniform_filter(hits.reshape(h, w), size, mode="constant").ravel()
        near = hits[texel[mine]] > 1e-9
        local = np.where(near, total[texel[mine]] / np.maximum(hits[texel[mine]], 1e-9),
                         bias2.mean())
        out[mine] = local / 4.0
        finer = bias2.mean() / 4.0
    return out


def texel_charts(atlas: Atlas, samples: Samples) -> np.ndarray:
    """(T,) a chart id per texel sample, unique across meshes."""
    layout = atlas.layout
    tri = atlas.triangle.ravel()[samples.texel]
    return layout.mesh_ids[tri].astype(np.int64) * (int(layout.chart.max()) + 1) \
        + layout.chart[tri]


class InterpolatedPasses:
    """`Passes` for every texel of `job` from passes that gather at the interpolation's points
    only: direct light is the full job's, each bounce gathers at the points and blends."""

    def __init__(self, full: Passes, points: Passes, interp: Interpolation):
        self.full, self.points, self.interp = full, points, interp
        self.job: BakeJob = full.job

    def direct(self) -> Direct:
        return self.full.direct()

    def record(self, progress: Progress | None = None,
               lit: LitSurfaces | None = None) -> Record:
        return self.points.record(progress, lit)

    def bounce(self, record: Record, radiosity: np.ndarray, e_direct: np.ndarray,
               sources: bool = True, vector: bool = False) -> Gathered:
        """Every texel's E, and (`at_points`) the gather's part at the points and its
        variance there, which the blend's bias estimate reads."""
        at = e_direct[self.interp.points]
        g = self.points.bounce(record, radiosity, at, sources, vector)
        part = g.irradiance - at
        return Gathered(e_direct + self.interp.expand(part),
                        self.interp.expand_variance(g.variance), (part, g.variance),
                        None if g.vector is None else self.interp.expand(g.vector))

    def record_to_host(self, record: Record) -> dict[str, np.ndarray] | None:
        return self.points.record_to_host(record)

    def record_from_host(self, host: dict[str, np.ndarray],
                         lit: LitSurfaces | None = None) -> Record | None:
        return self.points.record_from_host(host, lit)

    def release(self, record: Record) -> None:
        self.points.release(record)


def shrink_last(interp: Interpolation, b: Bounced, calibration: float) -> np.ndarray:
    """b's last gather with its points shrunk toward their neighbours (Interpolation.shrink,
    their variance estimates times the pilot's `calibration` of them), into b's E and
    variance; the squared bias estimate that adds. b.last keeps the points' own gathers,
    which the blend's bias estimate reads."""
    change, b.var_gather, bias2 = interp.shrink(*b.last.at_points, calibration)
    b.irradiance = b.irradiance + change
    return bias2
