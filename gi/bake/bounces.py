"""Bounces over the gather record (paper §6.4): trace once, bounce many.

Each bounce turns the irradiance E of the last one into the radiosity atlas B = rho E / pi and
gathers it through the record: E_next = E_direct + gather(B). `bounces` counts indirect
bounces: 0 is direct light only (the sun, lamps, area lights and the environment), each more
one more gather. `auto` bounces until the last one added less than `tolerance` of the energy,
then adds the geometric tail that the last two bounces imply (exact for an integrating sphere).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gi.atlas.dilate import Rings, gutter_rings
from gi.atlas.raster import Atlas
from gi.bake.leak_guard import fill_rejected, fill_rings
from gi.bake.passes import Gathered, Passes, Progress
from gi.bake.record import Record
from gi.bake.samples import Samples
from gi.core.color import LUMINANCE


@dataclass(frozen=True)
class AtlasField:
    """How per-texel values become the atlas a gather reads, the dilation steps found once for
    every bounce: texels the leak guard rejected take their valid neighbours' (None: none
    rejected), then the gutters are dilated so that rays landing near a chart's edge still
    find a value."""

    texel: np.ndarray  # (T,) the texels' flat atlas indices
    mask: np.ndarray  # (H, W) the atlas's texels
    gutter: Rings  # padding + 1 steps over the mask
    rejected: np.ndarray | None
    fill: Rings | None  # gi.bake.leak_guard.fill_rings


def atlas_field(atlas: Atlas, samples: Samples, padding: int,
                rejected: np.ndarray | None = None) -> AtlasField:
    """The AtlasField of a bake's atlas, its gutters `padding` wide, and the leak guard's
    `rejected` texels."""
    fill = fill_rings(atlas.mask, samples.texel, rejected) \
        if rejected is not None and rejected.any() else None
    return AtlasField(samples.texel, atlas.mask, gutter_rings(atlas.mask, padding),
                      rejected if fill is not None else None, fill)


def field_values(field: AtlasField, values: np.ndarray) -> np.ndarray:
    """(H*W, C) per-texel `values` (T, C) over the atlas (AtlasField)."""
    b = np.zeros((field.mask.size, values.shape[1]), np.float32)
    b[field.texel] = values
    if field.fill is not None:
        b[field.texel] = fill_rejected(field.mask, field.texel, b[field.texel],
                                       field.rejected, field.fill)
    return field.gutter.spread(b)


def radiosity(field: AtlasField, samples: Samples, e: np.ndarray) -> np.ndarray:
    """(H*W, 3) B = rho E / pi over the atlas (field_values)."""
    return field_values(field, samples.albedo * e / np.pi)


def variance_radiosity(field: AtlasField, samples: Samples, var_e: np.ndarray) -> np.ndarray:
    """(H*W, 3) Var(B) = (rho / pi)^2 Var(E) over the atlas (luminance albedo, every channel
    alike), gutters dilated as radiosity's, for the variance the bounces carry."""
    rho = samples.albedo @ LUMINANCE
    var = (var_e * rho * rho / np.pi ** 2)[:, None].astype(np.float32)
    # one channel dilated, then repeated: each channel's texels are the same numbers
    return np.repeat(field_values(field, var), 3, axis=1)


def propagated_variance(passes: Passes, record: Record, var_b: np.ndarray,
                        directions: int) -> np.ndarray:
    """(T,) the variance the landing texels' noise adds to each texel's gather:
    (pi / N)^2 sum_j Var B(r_j) for independent landings, as (pi / N) x a gather of Var B
    (exact for the cosine estimator, the default; the others' weights are approximated by it)."""
    zero = np.zeros((passes.job.texels, 3), np.float32)
    g = passes.bounce(record, var_b, zero, sources=False).irradiance
    return (np.pi / directions) * g[:, 0]


@dataclass
class Bounced:
    irradiance: np.ndarray  # (T, 3) E after the bounces
    no_bounce: np.ndarray  # (T, 3) E with no bounce (direct light and the environment)
    var_gather: np.ndarray  # (T,) variance of the last gather's estimate
    count: int  # bounces run
    converged: bool | None  # auto: whether the tolerance was met; None for a fixed count
    radiosity: np.ndarray  # (H*W, 3) the B the last gather read
    last: Gathered  # the last gather (gi.bake.sparse: with its part at the gather points)


def run_bounces(passes: Passes, record: Record, field: AtlasField, samples: Samples,
                e_direct: np.ndarray, bounces: int | str, max_bounces: int, tolerance: float,
                progress: Progress | None = None) -> Bounced:
    """E after `bounces` gathers over `record` (or `auto`: until the tolerance is met). A
    directional job's last gather also measures the irradiance vector: it sees every bounce
    before it through B, so it is the whole indirect light's."""
    zero = np.zeros((field.mask.size, 3), np.float32)
    b_last = zero
    auto = bounces == "auto"
    limit = max_bounces if auto else bounces
    directional = passes.job.directional

    def gather(e_prev: np.ndarray | None, last: bool) -> Gathered:
        nonlocal b_last
        b_last = zero if e_prev is None else radiosity(field, samples, e_prev)
        return passes.bounce(record, b_last, e_direct, vector=directional and last)

    last = gather(None, not auto and limit == 0)  # bounces = 0: direct light, the environment
    e, var_gather = last.irradiance, last.variance
    direct_total = e.copy()
    run, converged, prev_step = 0, None, None
    while run < limit:
        last = gather(e, not auto and run + 1 == limit)
        e_next, var_gather = last.irradiance, last.variance
        increment = e_next - e
        step = float(np.abs(increment).sum(axis=0) @ LUMINANCE)
        total = float(np.abs(e_next).sum(axis=0) @ LUMINANCE)
        e, run = e_next, run + 1
        if progress:
            progress("bounce", run, limit if not auto else run)
        if auto:
            if total == 0 or step <= tolerance * total:
                converged = True
                if prev_step and 0 < step < prev_step:  # the geometric tail still to come
                    r = step / prev_step
                    e = e + increment * (r / (1 - r))
                break
            prev_step = step
    if auto and converged is None:
        converged = False
    if directional and last.vector is None:  # auto: the last gather is known only now
        last = passes.bounce(record, b_last, e_direct, vector=True)  # the same E, and V
    return Bounced(e, direct_total, var_gather, run, converged, b_last, last)
