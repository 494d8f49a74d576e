"""The leak guard (kernels/leak_guard.cl): texels whose sample point sits inside geometry.

A floor that runs under a wall thinner than a texel has texels whose sample point lies inside
the wall. Their rays start inside it and see the backs of its faces (or, double-sided, the
lit face of the wall from behind); their value belongs to neither room, and any gather ray
that lands on their footprint on the dark side would read it: light crossing the wall.

The guard surveys each texel's hemisphere with SURVEY_RAYS rays; where more than BACKFACE_LIMIT
of them hit a back face the texel is rejected (as lightmapper.h and Godot's lightmapper do):
  - its value is filled from its valid neighbours (the same dilation as the gutters), and
  - a gather sample landing on it takes the valid neighbour nearest the landing point
    (gather_record.cl), the texel on the landing point's side of the wall.
A closed room's texels see no back faces, so they are never touched. Two-sided surfaces seen
from behind count as backs too: a scene whose texels legitimately face the back of two-sided
cards (foliage) should bake with `--no-leak-guard`.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl

from gi.atlas.dilate import Rings, rings
from gi.core.runtime import Runtime, device_buffer, get_program, spread, to_device

SURVEY_RAYS = 32
BACKFACE_LIMIT = 0.5  # more than half the hemisphere shows backs: the point is inside
FILL_STEPS = 4  # rejected runs up to this many texels wide are filled from both sides


def _survey(rt: Runtime, bvh, samples, eps: float, rays: int, seed: int,
           index: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(back-face hits, sum of 1 / t) of `rays` rays from texels `index` (None: all)."""
    count = len(samples.position) if index is None else len(index)
    back, inv = np.empty(count, np.float32), np.empty(count, np.float32)
    if count == 0:
        return back, inv
    bufs = device_buffer(rt, back.nbytes), device_buffer(rt, inv.nbytes)
    idx = to_device(rt, np.ascontiguousarray(index if index is not None else [0], np.uint32))
    get_program(rt, "leak_guard.cl").backface_fraction(
        rt.queue, *spread(count), *bvh.kernel_args(), samples.position_buf,
        samples.geo_normal_buf, np.uint32(count), np.float32(eps), np.uint32(rays),
        np.uint32(seed), np.int32(index is not None), idx, *bufs)
    for host, buf in zip((back, inv), bufs):
        cl.enqueue_copy(rt.queue, host, buf)
    return back, inv


def hemisphere_survey(rt: Runtime, bvh, samples, eps: float, rays: int = SURVEY_RAYS,
                     seed: int = 0) -> tuple[np.ndarray, np.ndarray, int]:
    """(T,) the fraction of each texel's (cosine-weighted) hemisphere that is a back face, as
    the rays cast there saw it; (T,) the harmonic mean distance of what its rays hit (inf where
    all miss); and the rays cast.

    In two halves: rays / 2 at every texel, the other half (another shift) only where the
    first saw a back face. A texel whose first half saw none has at most half its rays on
    backs, which is not over BACKFACE_LIMIT: the guard's verdict is the one all its rays would
    give, and most texels (those that see no back face) cost half the rays."""
    half = max(rays // 2, 1)
    back, inv = _survey(rt, bvh, samples, eps, half, seed, None)
    count = np.full(len(back), half, np.float32)
    again = np.nonzero(back > 0)[0] if rays > half else np.zeros(0, np.int64)
    more_back, more_inv = _survey(rt, bvh, samples, eps, rays - half, seed + 0x5EED, again)
    back[again] += more_back
    inv[again] += more_inv
    count[again] += rays - half
    harmonic = np.where(inv > 0, count / np.maximum(inv, 1e-30), np.inf).astype(np.float32)
    return back / count, harmonic, int(count.sum())


def survey_rays(texels: int, runs: bool) -> int:
    """At most the rays `hemisphere_survey` casts from `texels` texels: SURVEY_RAYS each (the
    second half runs only where the first saw a back face); none where it does not run."""
    return texels * SURVEY_RAYS if runs else 0


def backface_fraction(rt: Runtime, bvh, samples, eps: float, rays: int = SURVEY_RAYS,
                      seed: int = 0) -> np.ndarray:
    """(T,) the fraction of each texel's (cosine-weighted) hemisphere that is a back face."""
    return hemisphere_survey(rt, bvh, samples, eps, rays, seed)[0]


def landing_mask(shape: tuple[int, int], texel: np.ndarray,
                 rejected: np.ndarray | None) -> np.ndarray:
    """(H * W) uint8 for the record kernels: 0 where a texel was rejected, else 1."""
    valid = np.ones(shape[0] * shape[1], np.uint8)
    if rejected is not None:
        valid[texel[rejected]] = 0
    return valid


def fill_rings(mask: np.ndarray, texel: np.ndarray, rejected: np.ndarray) -> Rings:
    """The dilation steps (gi.atlas.dilate) that fill_rejected runs over the (H, W) atlas
    `mask` less the rejected texels: found once, for every bounce."""
    valid = mask.copy().ravel()
    valid[texel[rejected]] = False
    return rings(valid.reshape(mask.shape), FILL_STEPS)


def fill_rejected(mask: np.ndarray, texel: np.ndarray, values: np.ndarray,
                  rejected: np.ndarray, steps: Rings | None = None) -> np.ndarray:
    """`values` (T, C) at the atlas's texels with the rejected ones replaced by the mean of
    their valid neighbours (dilated up to FILL_STEPS texels; farther ones keep their value);
    `steps`: fill_rings's, where the caller kept them."""
    if not rejected.any():
        return values
    steps = steps or fill_rings(mask, texel, rejected)
    img = np.zeros((mask.size, int(np.prod(values.shape[1:], dtype=int))), np.float32)
    img[texel] = values.reshape(len(values), -1)
    filled = steps.spread(img)
    out = values.copy()
    sel = texel[rejected]
    ok = steps.reached.ravel()[sel]
    out[np.nonzero(rejected)[0][ok]] = filled[sel[ok]].reshape((-1,) + values.shape[1:])
    return out
