"""Error estimates that cover the truth: each texel's standard error, calibrated.

A texel's E = lights + gather, each part a stratified mean (kernels/sampling.cl): its pair
variance is an honest upper bound, but the Hammersley nets converge faster than the strata it
assumes, so on its own it overstates the error 1.5-3x (and the more, the more samples). The
factor is measured, not guessed: at PILOT_TEXELS texels picked at random the bake is repeated
REPLICATES times with independent seeds, the same sample counts and the same radiosity, and
the spread of those replicates against their pair variances gives

    c_lights = median over the pilot of var_replicates(lights) / var_pairs(lights)
               / median(chi^2_{R-1} / (R-1)),                  c_gather likewise,

so that sigma^2 = c_lights var_lights + c_gather var_gather + var_bounces per texel. The last
term is what the gather's noise does through the bounces: B = rho E / pi at the texels a ray
lands on is itself noisy, Var = (pi / N)^2 sum_j Var B(r_j) for independent landings, which
one more gather over the record computes (the replicates share B, so they do not see it).
The 95% interval's half-width is Z95 x sigma, with Z95 the 95% quantile of |replicate -
mean of the others| / (sigma sqrt(1 + 1/(R-1))) over the pilot (1.96 for normal errors): the
interval is calibrated as a whole, not only its scale.

The pilot costs R x PILOT_TEXELS texels' samples: under 2% of a 512^2 bake, at most a quarter
of a tiny one.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gi.bake.lights import lights_stage
from gi.bake.lit import LitSurfaces
from gi.bake.passes import BakeJob, PassesFactory
from gi.bake.plan import Plan
from gi.core.color import LUMINANCE
from gi.core.runtime import Runtime
from gi.scene.model import Scene
from gi.trace.bvh import BVH

Z_NORMAL = 1.96  # the two-sided 95% point of the normal distribution
FLOOR = 0.01  # relative errors are taken against max(E, FLOOR x mean E)
PILOT_TEXELS = 512
MIN_PILOT_TEXELS = 128
PILOT_SHARE = 16  # a pilot of at most 1/16 of the texels (then R/16 of the bake's samples)
REPLICATES = 4
POOL = 3  # texels a side of the window each texel's variance is pooled over
SEED_STRIDE = 104729  # replicate r's seed: the bake's + r x this (a prime, far from rounds')


@dataclass(frozen=True)
class Calibration:
    """What the pilot measured (for the report) and the interval it gives."""

    lights: float  # c_lights: true variance / pair variance of the light samples
    gather: float  # c_gather: the same for the gather
    z95: float  # the 95% interval's half-width in standard errors
    texels: int  # pilot texels
    replicates: int

    def to_json(self) -> dict:
        return {"c_lights": round(self.lights, 4), "c_gather": round(self.gather, 4),
                "z95": round(self.z95, 4), "pilot_texels": self.texels,
                "replicates": self.replicates}


UNCALIBRATED = Calibration(1.0, 1.0, Z_NORMAL, 0, 0)


def pool_variance(var: np.ndarray, texel: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(T,) each texel's variance averaged with its filled neighbours' (POOL x POOL texels of
    the atlas). One texel's pair variance is a noisy estimate, and worst where its error comes
    from rare bright hits (a sunlit patch seen through a few rays): pooling over a surface's
    neighbourhood, where the true variance varies slowly, steadies it. Charts lie at least
    `padding` >= 2 texels apart, so a 3 x 3 window never reaches into another chart."""
    from scipy.ndimage import uniform_filter  # when used: gi.cli.bake preloads scipy

    h, w = mask.shape
    img = np.zeros(h * w)
    img[texel] = var
    filled = mask.astype(float)
    total = uniform_filter(img.reshape(h, w), POOL, mode="constant")
    count = uniform_filter(filled, POOL, mode="constant")
    return (total / np.maximum(count, 1e-12)).ravel()[texel]


def pilot_texels(count: int, seed: int, exclude: np.ndarray | None = None) -> np.ndarray:
    """Sorted indices of the pilot: min(PILOT_TEXELS, count / PILOT_SHARE) texels (at least
    MIN_PILOT_TEXELS), drawn by `seed`, none of `exclude` (bool mask)."""
    pool = np.arange(count) if exclude is None else np.nonzero(~exclude)[0]
    size = min(len(pool), max(MIN_PILOT_TEXELS, min(PILOT_TEXELS, count // PILOT_SHARE)))
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(pool, size, replace=False)) if size else pool[:0]


def _ratio(empirical: np.ndarray, estimated: np.ndarray, replicates: int) -> float:
    """The typical texel's true / estimated variance: the median over texels of empirical /
    estimated, divided by the median of chi^2_k / k (k = R - 1, the replicates' degrees of
    freedom), which is what the ratio's median is when the estimate is exact. A median, so
    that neither a texel whose pair variance happened to be 0 nor one with a rare bright hit
    sets the factor for all. 1 where nothing varies."""
    ok = estimated > 0
    if not ok.any():
        return 1.0
    k = replicates - 1
    return float(np.median(empirical[ok] / estimated[ok]) / (chi2_median(k) / k))


def calibrate(lights: np.ndarray, gather: np.ndarray, var_lights: np.ndarray,
              var_gather: np.ndarray) -> Calibration:
    """The calibration from R replicates (R, P, 3) of each part at the pilot's P texels, and
    the bake's own pair variances (P,) of each there. Each texel's ratio counts alike (a median
    of ratios, not a ratio of sums), as errors are judged relative to each texel's E: a bright
    texel's large absolute variance does not set the factor for the dark ones."""
    r, p = lights.shape[:2]
    if r < 2 or p == 0:
        return UNCALIBRATED
    lum_l, lum_g = lights @ LUMINANCE, gather @ LUMINANCE  # (R, P)
    c_l = _ratio(lum_l.var(axis=0, ddof=1), var_lights, r)
    c_g = _ratio(lum_g.var(axis=0, ddof=1), var_gather, r)
    sigma = np.sqrt(np.maximum(c_l * var_lights + c_g * var_gather, 0.0))
    total = lum_l + lum_g
    others = (total.sum(axis=0) - total) / (r - 1)  # leave-one-out means
    scale = sigma * np.sqrt(1 + 1 / (r - 1))
    ok = scale > 0
    if not ok.any():
        return Calibration(c_l, c_g, Z_NORMAL, p, r)
    z = np.abs(total - others)[:, ok] / scale[ok]
    return Calibration(c_l, c_g, float(np.quantile(z, 0.95)), p, r)


def standard_error(cal: Calibration, var_lights: np.ndarray, var_gather: np.ndarray,
                   var_bounces: np.ndarray | float = 0.0) -> np.ndarray:
    """(T,) each texel's calibrated standard error of E's luminance."""
    return np.sqrt(np.maximum(cal.lights * var_lights + cal.gather * var_gather
                              + var_bounces, 0.0)).astype(np.float32)


def estimated_error(e: np.ndarray, std: np.ndarray, z: float = Z_NORMAL) -> np.ndarray:
    """(T,) the estimated 95% relative error of each texel's E: z sigma / max(|E|, floor)."""
    lum = e @ LUMINANCE
    floor = FLOOR * max(float(np.abs(lum).mean()), 1e-30)
    return z * std / np.maximum(np.abs(lum), floor)


def calibration_stage(rt: Runtime, make: PassesFactory, job: BakeJob, bvh: BVH, scene: Scene,
                      plan: Plan, radiosity: np.ndarray | None, var_lights: np.ndarray,
                      var_gather: np.ndarray, exclude: np.ndarray | None,
                      lit: LitSurfaces | None = None) -> Calibration:
    """The pilot (gi.bake.calibrate): REPLICATES bakes of a few texels (none of `exclude`:
    the rejected ones, and those the sparse gather blends) with other seeds, the same counts
    and the radiosity the last gather read (None: no gather), by the bake's own passes
    (`make`, its PassesFactory) and lit-surface samples of `lit`. Depth separation's
    directions are shared by every texel, so its gather is not replicated (c_gather = 1)."""
    index = pilot_texels(job.texels, job.seed, exclude)
    lights, gather = [], []
    for r in range(1, REPLICATES + 1):
        # the pilot estimates E's error: no irradiance vector
        sub = job.subset(index, seed=job.seed + SEED_STRIDE * r, directional=False)
        run = make(rt, sub, bvh, None)
        lights.append(lights_stage(run, scene, plan, sub.normal)[0])
        zero = np.zeros((len(index), 3), np.float32)
        if radiosity is None or sub.global_directions is not None:
            gather.append(zero)
            continue
        record = run.record(lit=lit)
        gather.append(run.bounce(record, radiosity, zero).irradiance)
        run.release(record)
    cal = calibrate(np.stack(lights), np.stack(gather), var_lights[index], var_gather[index])
    if radiosity is not None and job.global_directions is not None:
        cal = replace(cal, gather=1.0)
    return cal


def chi2_median(k: int) -> float:
    """The median of the chi-squared distribution with k degrees of freedom: 2 P^-1(k/2, 1/2),
    P the regularised lower incomplete gamma function (scipy.stats.chi2's own ppf, without
    importing scipy.stats: 2 s of a bake's start-up)."""
    from scipy.special import gammaincinv

    return float(2.0 * gammaincinv(k / 2.0, 0.5))
