"""Ask for an error or a time instead of knobs: `--target-error` and `--time-budget`.

Both start from an ordinary bake with few directions (bounces to `auto`) and then refine it in
rounds. A round gives the chosen texels as many new gather directions and area-light samples as
they have had so far, with a new seed, and estimates E = lights + gather(B) afresh there, where
B = rho E / pi is the radiosity of the estimate so far (the first bake's, refined by each round).
Each round is a new estimate of the same quantity, so rounds are merged by their sample counts,

    mean = (n1 m1 + n2 m2) / (n1 + n2),   var(mean) = (n1^2 v1 + n2^2 v2) / (n1 + n2)^2,

and the result is that of one estimate with all the samples: more directions only where the
estimate says the error is high.

The error a texel is judged by is its estimated 95% relative error, z95 sigma / E (sigma: the
calibrated standard error of E's luminance, gi.bake.calibrate, with the first bake's pilot), E
floored at FLOOR of the mean so that black texels do not ask for endless samples. The result
is calibrated afresh at the end, by replicating each pilot texel's whole history of rounds.

- `bake_to_target(E)`: rounds over every texel above E until none is (or MAX_DIRECTIONS).
- `bake_in_budget(S)`: rounds over the worse half of the texels, as long as the next round's
  time, predicted from the rays per second measured so far, fits in what is left of S.

What the estimate cannot see, it cannot refine: bias (too few bounces: the first bake runs them
to a tolerance tied to the target), and the noise of B itself, which reaches a texel through the
gathers of the first bake and of rounds run before B was refined.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from gi.bake.bounces import atlas_field, radiosity
from gi.bake.cache import StageCache
from gi.bake.calibrate import (REPLICATES, SEED_STRIDE, Calibration, calibrate, estimated_error,
                               pilot_texels, standard_error)
from gi.bake.leak_guard import fill_rejected
from gi.bake.direct import direct_rays
from gi.bake.passes import DevicePasses, PassesFactory, Progress
from gi.bake.lights import lights_stage
from gi.bake.pipeline import bake, with_lightmaps
from gi.bake.result import BakeResult
from gi.bake.plan import Plan
from gi.bake.settings import MAX_DIRECTIONS, BakeSettings
from gi.core.errors import SettingError
from gi.core.runtime import Runtime
from gi.scene.model import Scene

RECORD_CHUNK = 1 << 24  # rays per refinement trace (64 MiB of record)
SAFETY = 0.6  # of the time left, what a round may be predicted to take (rates vary)


@dataclass
class Estimate:
    """E = lights + gather per texel, each part with its sample count and variance."""

    lights: np.ndarray  # (T, 3)
    var_lights: np.ndarray  # (T,)
    light_count: np.ndarray  # (T,) area-light samples so far
    gather: np.ndarray  # (T, 3)
    var_gather: np.ndarray  # (T,)
    directions: np.ndarray  # (T,) gather directions so far
    rays: int = 0  # rays cast by the refinement rounds

    @property
    def irradiance(self) -> np.ndarray:
        return self.lights + self.gather

    def error(self, cal: Calibration) -> np.ndarray:
        """(T,) each texel's estimated 95% relative error under calibration `cal`."""
        return estimated_error(self.irradiance,
                               standard_error(cal, self.var_lights, self.var_gather), cal.z95)


def merge(mean: np.ndarray, var: np.ndarray, count: np.ndarray, index: np.ndarray,
          new_mean: np.ndarray, new_var: np.ndarray, new_count: int) -> None:
    """Pool a new estimate of `new_count` samples into rows `index`, in place."""
    n1 = count[index].astype(np.float64)
    n = n1 + new_count
    w1, w2 = n1 / n, new_count / n
    shape = (-1,) + (1,) * (mean.ndim - 1)
    mean[index] = w1.reshape(shape) * mean[index] + w2.reshape(shape) * new_mean
    var[index] = w1 * w1 * var[index] + w2 * w2 * new_var
    count[index] = n


class Refiner:
    """What every round needs, made once from the first bake. A round runs the bake's own
    Passes (gi.bake.passes, made by `make`, the bake's factory) over a subset of its job: the
    same kernels, the same rules."""

    def __init__(self, rt: Runtime, result: BakeResult, make: PassesFactory):
        self.rt, self.result, self.make = rt, result, make
        s = result.settings
        self.light_samples = result.job.light_samples
        self.gathers = result.plan.gather
        self.field = atlas_field(result.atlas, result.samples, s.padding, result.rejected)
        self.b = radiosity(self.field, result.samples, result.irradiance) \
            if self.gathers else None
        count = len(result.samples.texel)
        lights = result.lights.astype(np.float64)
        self.estimate = Estimate(
            lights, result.var_lights.astype(np.float64),
            np.full(count, max(self.light_samples, 1), np.int64),
            result.irradiance.astype(np.float64) - lights,
            result.var_gather.astype(np.float64), np.full(count, s.directions, np.int64))
        self.round = 0
        self.update_s = 0.0  # the last radiosity update's time: a round's fixed cost
        self.cal = result.calibration  # the first bake's pilot: decides which texels to refine
        self.pilot_size = len(pilot_texels(count, s.seed, result.rejected))
        self.seeds: list[int] = []  # each round's seed

    @property
    def refinable(self) -> bool:
        """Whether another round can change anything (some part of E is sampled)."""
        return self.gathers or self.light_samples > 0

    def rays_per_texel(self, index: np.ndarray) -> np.ndarray:
        """The rays a round casts for each texel of `index` (its counts double)."""
        est, lights = self.estimate, len(self.result.scene.lights)
        rays = np.zeros(len(index), np.int64)
        if self.gathers:
            rays += est.directions[index]
        if self.light_samples:
            rays += direct_rays(1, lights, 0, est.light_count[index], self.result.plan.shadows,
                                self.result.job.shadow_samples)
        return rays

    def run(self, index: np.ndarray) -> None:
        """One round over texels `index`: each gets as many new samples as it has had."""
        self.round += 1
        seed = self.result.settings.seed + 7919 * self.round
        self.seeds.append(seed)
        est = self.estimate
        counts = np.stack([est.directions[index], est.light_count[index]], axis=1)
        for n, m in np.unique(counts, axis=0):  # one pass per sample count, bounded memory
            group = index[(counts[:, 0] == n) & (counts[:, 1] == m)]
            n = int(min(n, MAX_DIRECTIONS - n))
            step = max(1, RECORD_CHUNK // max(n, 1))
            for first in range(0, len(group), step):
                self._refine(group[first:first + step], n, int(m), seed)
        if self.gathers:  # later rounds gather from the refined radiosity
            t = time.perf_counter()
            r = self.result
            self.b = radiosity(self.field, r.samples, est.irradiance.astype(np.float32))
            self.update_s = time.perf_counter() - t

    def _refine(self, index: np.ndarray, n: int, m: int, seed: int) -> None:
        """n new directions and m new area-light samples for each texel of `index`."""
        r, est = self.result, self.estimate
        job = r.job.subset(index, light_samples=m, directions=max(n, 1), seed=seed,
                           lit_samples=self.lit_samples(n),
                           directional=False)  # E's refinement: the first bake's V stands
        passes = self.make(self.rt, job, r.bvh, None)
        if self.light_samples:
            e, v, _, cast = lights_stage(passes, r.scene, r.plan, job.normal)
            merge(est.lights, est.var_lights, est.light_count, index, e, v, m)
            est.rays += cast
        if self.gathers and n > 0:
            record = passes.record(lit=r.lit)
            g = passes.bounce(record, self.b, np.zeros((len(index), 3), np.float32))
            passes.release(record)
            merge(est.gather, est.var_gather, est.directions, index, g.irradiance, g.variance,
                  n)
            est.rays += record.rays

    def lit_samples(self, directions: int) -> int:
        """A round's lit-surface samples for `directions`: the first bake's share of them."""
        first = self.result.job
        return first.lit_samples * directions // max(first.directions, 1)

    def history(self, directions: int, light_count: int) -> list[tuple[int, int]]:
        """(directions, light samples) of each estimate merged into a texel's: the first
        bake's, then its rounds' (each as many new samples as it had)."""
        n, m = self.result.settings.directions, max(self.light_samples, 1)
        out = [(n, m)]
        while n < directions:
            step = int(min(n, MAX_DIRECTIONS - n))
            out.append((step, m))
            n, m = n + step, 2 * m
        return out

    def calibrate(self) -> Calibration:
        """The pilot for the refined result: each pilot texel's history of estimates, replayed
        REPLICATES times with other seeds (and the final radiosity), merged as the rounds were."""
        est, r = self.estimate, self.result
        index = pilot_texels(len(est.directions), r.settings.seed, r.rejected)
        lights = np.zeros((REPLICATES, len(index), 3))
        gather = np.zeros((REPLICATES, len(index), 3))
        keys = np.stack([est.directions[index], est.light_count[index]], axis=1)
        for key in np.unique(keys, axis=0):
            sel = np.nonzero((keys == key).all(axis=1))[0]
            for rep in range(REPLICATES):
                rl = Estimate(np.zeros((len(sel), 3)), np.zeros(len(sel)),
                              np.zeros(len(sel), np.int64), np.zeros((len(sel), 3)),
                              np.zeros(len(sel)), np.zeros(len(sel), np.int64))
                for t, (n, m) in enumerate(self.history(int(key[0]), int(key[1]))):
                    seed = r.settings.seed + SEED_STRIDE * (rep + 1) + 7919 * t
                    job = r.job.subset(index[sel], light_samples=m if self.light_samples
                                       else 0, directions=n, seed=seed, directional=False,
                                       lit_samples=self.lit_samples(n))
                    passes = self.make(self.rt, job, r.bvh, None)
                    rows = np.arange(len(sel))
                    if self.light_samples or t == 0:
                        e, v, *_ = lights_stage(passes, r.scene, r.plan, job.normal)
                        merge(rl.lights, rl.var_lights, rl.light_count, rows, e, v, m)
                    if self.gathers:
                        record = passes.record(lit=r.lit)
                        g = passes.bounce(record, self.b, np.zeros((len(sel), 3), np.float32))
                        passes.release(record)
                        merge(rl.gather, rl.var_gather, rl.directions, rows, g.irradiance,
                              g.variance, n)
                lights[rep, sel], gather[rep, sel] = rl.lights, rl.gather
        return calibrate(lights, gather, est.var_lights[index], est.var_gather[index])

    def finish(self, mode: str, goal: float, seconds: float, met: bool) -> BakeResult:
        est, r = self.estimate, self.result
        cal = self.calibrate()
        std = standard_error(cal, est.var_lights, est.var_gather)
        err = estimated_error(est.irradiance, std, cal.z95)
        rays = dict(r.rays)
        rays["refine"] = int(est.rays)
        timings = dict(r.timings)
        timings["refine_s"] = seconds
        info = {"mode": mode, "goal": goal, "met": bool(met), "rounds": self.round,
                "refine_seconds": round(seconds, 4), "refine_rays": int(est.rays),
                "directions": {"min": int(est.directions.min()),
                               "mean": float(est.directions.mean()),
                               "max": int(est.directions.max())},
                "estimated_error_95": {"mean": float(err.mean()),
                                       "p95": float(np.percentile(err, 95)),
                                       "max": float(err.max())}}
        e = est.irradiance.astype(np.float32)
        if self.field.fill is not None:
            e = fill_rejected(r.atlas.mask, r.samples.texel, e, r.rejected, self.field.fill)
        refined = replace(r, irradiance=e, std_error=std, calibration=cal, rays=rays,
                          timings=timings,
                          lights=est.lights.astype(np.float32),
                          var_lights=est.var_lights.astype(np.float32),
                          var_gather=est.var_gather.astype(np.float32), adaptive=info)
        return with_lightmaps(refined, timings)


def _refinable_settings(settings: BakeSettings) -> None:
    """The rounds trace rays and shoot shadow rays: refuse methods they would silently mix."""
    if settings.visibility != "rays":
        raise SettingError("BakeSettings.visibility", settings.visibility,
                           "a target error or a time budget refines with rays: use rays")


MAX_BUDGET_S = 7 * 24 * 3600.0  # a week: beyond, a budget is no budget (and inf is not one)


def first_settings(settings: BakeSettings, target: float | None = None) -> BakeSettings:
    """The first bake's settings: bounces to `auto`, their truncation (bias the estimate
    cannot see) kept to a tenth of the target; every texel gathered (gi.bake.sparse's blend
    has a bias the rounds cannot refine away)."""
    if target is not None:
        check_target(target)
    if settings.indirect_spacing not in ("auto", 1):  # rounds refine texel by texel
        raise SettingError("BakeSettings.indirect_spacing", settings.indirect_spacing,
                           "a target error or a time budget refines every texel's own gather:"
                           " use 1 or auto (which is 1 here)")
    # auto bounces stop once a bounce changes E (over the atlas) by less than a tenth of the
    # error budget, and the geometric tail is added: a tighter stop costs gathers no target
    # asks for
    tolerance = settings.tolerance if target is None else target / 10
    return replace(settings, bounces="auto", tolerance=tolerance, indirect_spacing=1).check()


def check_target(target: float) -> None:
    if not 0 < target < 1:
        raise SettingError("target_error", target, "a relative error in (0, 1), e.g. 0.02")


def _first_plan(plan: Plan | None) -> Plan | None:
    """The first bake's plan: one that bounces runs them to `auto`, every texel gathered."""
    if plan is None:
        return None
    return replace(plan, bounces=plan.bounces if plan.bounces == 0 else "auto",
                   indirect_spacing=1)


def bake_to_target(rt: Runtime, scene: Scene, settings: BakeSettings, target: float,
                   plan: Plan | None = None, cache: StageCache | None = None,
                   progress: Progress | None = None,
                   passes: PassesFactory = DevicePasses) -> BakeResult:
    """Refine until every texel's estimated 95% relative error is at most `target`; the first
    bake and every round run on `passes` (gi.bake.pipeline.bake's factory)."""
    check_target(target)
    _refinable_settings(settings)
    # bounce truncation is bias the estimate cannot see: keep it well under the target
    result = bake(rt, scene, first_settings(settings, target), plan=_first_plan(plan),
                  cache=cache, progress=progress, passes=passes, post=False)
    t = time.perf_counter()
    ref = Refiner(rt, result, passes)
    while ref.refinable:
        est = ref.estimate
        err = est.error(ref.cal)
        todo = np.nonzero((err > target) & (est.directions < MAX_DIRECTIONS))[0]
        if not len(todo):
            break
        if progress:
            progress("refine", ref.round + 1, ref.round + 1)
        ref.run(todo)
    err = ref.estimate.error(ref.cal)
    return ref.finish("target-error", target, time.perf_counter() - t,
                      bool(np.all(err <= target)))


def bake_in_budget(rt: Runtime, scene: Scene, settings: BakeSettings, seconds: float,
                   plan: Plan | None = None, cache: StageCache | None = None,
                   progress: Progress | None = None,
                   passes: PassesFactory = DevicePasses) -> BakeResult:
    """The lowest estimated error this device reaches in `seconds` (first bake included), the
    first bake and every round on `passes`."""
    if not 0 < seconds < MAX_BUDGET_S:
        raise SettingError("time_budget", seconds,
                           f"a number of seconds > 0 and below {MAX_BUDGET_S:g}")
    _refinable_settings(settings)
    t0 = time.perf_counter()
    result = bake(rt, scene, first_settings(settings), plan=_first_plan(plan), cache=cache,
                  progress=progress, passes=passes, post=False)
    t = time.perf_counter()
    tm = result.timings  # rays per second of the passes that trace (not the atlas's set-up)
    rate = (result.rays["gather"] + result.rays["direct"]) / max(
        tm["direct_s"] + tm["trace_s"] + tm["bounces_s"], 1e-9)
    ref = Refiner(rt, result, passes)
    slow = 1.0
    while ref.refinable:
        est = ref.estimate
        err = est.error(ref.cal)
        open_ = np.nonzero((err > 0) & (est.directions < MAX_DIRECTIONS))[0]
        if not len(open_):
            break
        worst = open_[np.argsort(-err[open_], kind="stable")][:max(1, (len(open_) + 1) // 2)]
        cost = np.cumsum(ref.rays_per_texel(worst))
        # the final calibration replays the pilot's share of every sample cast so far and of
        # this round's: reserve its time too
        share = REPLICATES * ref.pilot_size / max(len(est.directions), 1)
        spent = est.rays + result.rays["gather"] + result.rays["direct"]
        left = SAFETY * (seconds - (time.perf_counter() - t0)) - 2 * ref.update_s \
            - share * spent / rate
        fits = int(np.searchsorted(cost, left * rate / slow / (1 + share), side="right"))
        if fits < min(len(worst), 64):  # not even a useful round left
            break
        if progress:
            progress("refine", ref.round + 1, ref.round + 1)
        r0, rays0 = time.perf_counter(), est.rays
        ref.run(worst[:fits])
        took = time.perf_counter() - r0
        # how much slower than predicted the round ran (costlier texels, a busy machine)
        slow = min(max(took * rate / max(est.rays - rays0, 1), 1.0), 3.0)
        rate = (est.rays - rays0) / max(took - ref.update_s, 1e-9)
    total = time.perf_counter() - t0
    return ref.finish("time-budget", seconds, time.perf_counter() - t, total <= seconds)
