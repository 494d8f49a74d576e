"""Texels the sparse gather's blend cannot serve, gathered at themselves after the bounces.

The blend (gi.bake.sparse) takes E as near-linear over a cell where Ward's test says so from
the geometry. That test sees distances, not the occlusion of a bright source: at the mouth
of the 10 cm gap behind builtin:room's sofa, the wall's first row inside the gap (a cell of
spacing 2, its corners 3 cm above and below) blended the open wall above (E 900) with the
gap (205) and read 550, against 341 in the converged bake and 342 gathered at every texel:
the bright line along the sofa's top in its FLIP map. Such a cell shows itself once its
corners are gathered: their gathers' luminance is more than RATIO apart, and apart by more
than Z of their standard deviations (so noise alone, in a dark corner, seldom flags one).
Each blended texel of such a cell is then gathered at itself, with the bake's directions,
over the radiosity the last bounce read (and over none, for the no-bounce E of direct.exr),
and takes that in place of the blend, the auto bounces' geometric tail (gi.bake.bounces)
kept. Its error estimate is its own gather's, without the blend's bias.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gi.bake.bounces import Bounced
from gi.bake.lit import LitSurfaces
from gi.bake.passes import BakeJob, PassesFactory
from gi.bake.sparse import Interpolation
from gi.core.color import LUMINANCE
from gi.core.runtime import Runtime
from gi.trace.bvh import BVH

RATIO = 2.0  # corners' gathers this far apart in luminance: the cell is not near-linear
# and apart by this many of their standard deviations. The points' variance estimates are
# raw (the pilot calibrates them later), and where few of 100-odd rays see a bright patch
# they run a few times low: at Z = 3, on builtin:room 320² (spacing 4, 256 directions, one
# bounce) the flagged texels' own gathers summed more squared error against a bake that
# gathers every texel than their blend did (2.6e6 against 1.9e6), at Z = 5 less (0.9e5
# against 1.8e5; at 512² and 128 directions 1.2e6 against 2.0e6; tests/bake/test_regather.py)
Z = 5.0
# the regathered texels' directions: their own, not those of the points with their indices
SEED_OFFSET = 15485863


def disagreeing(interp: Interpolation, part: np.ndarray, var: np.ndarray,
                rejected: np.ndarray | None = None) -> np.ndarray:
    """(n,) the blended texels (none of `rejected`, none a gather point: a point that blends
    a coarser cell takes its own gather back through its surplus, gi.bake.surplus) whose
    corners that weigh in disagree: the gathers' parts at the points `part` (G, 3), with
    variances `var` (G,) (module comment)."""
    lum = part @ LUMINANCE
    c = np.maximum(interp.corner, 0)
    weighs = (interp.corner >= 0) & (interp.weight > 0)
    rows = np.arange(len(c))
    hi = c[rows, np.argmax(np.where(weighs, lum[c], -np.inf), axis=1)]
    lo = c[rows, np.argmin(np.where(weighs, lum[c], np.inf), axis=1)]
    apart = lum[hi] - lum[lo]
    flagged = (interp.level > 1) & (lum[hi] > RATIO * lum[lo]) & \
        (apart * apart > Z * Z * (var[hi] + var[lo]))
    flagged[interp.points] = False
    if rejected is not None:
        flagged &= ~rejected
    return np.nonzero(flagged)[0]


@dataclass
class Regathered:
    """What the texels the blend could not serve read when gathered at themselves."""

    texels: np.ndarray  # (n,) texel-sample indices
    irradiance: np.ndarray  # (n, 3) E after the bounces, the geometric tail included
    no_bounce: np.ndarray  # (n, 3) E with no bounce
    variance: np.ndarray  # (n,) the last gather's variance (luminance)
    vector: np.ndarray | None  # (n, 3, 3) the last gather's part of the irradiance vector
    rays: int

    def into(self, b: Bounced, vector: np.ndarray | None, vec_direct: np.ndarray | None
             ) -> None:
        """Put these texels' values into the bounces' E, no-bounce E and gather variance,
        and into the irradiance `vector` (the lights' `vec_direct` plus the gather's), in
        place."""
        t = self.texels
        b.irradiance[t], b.no_bounce[t], b.var_gather[t] = \
            self.irradiance, self.no_bounce, self.variance
        if vector is not None and self.vector is not None:
            vector[t] = vec_direct[t] + self.vector


def regather(rt: Runtime, make: PassesFactory, job: BakeJob, bvh: BVH,
             interp: Interpolation | None, b: Bounced, e_direct: np.ndarray,
             lit: LitSurfaces | None, rejected: np.ndarray | None) -> Regathered | None:
    """The texels of `job` whose cells' corners disagree after the bounces `b` (the
    interpolation's last gather), gathered by the bake's own passes (`make`); None if none
    (or no interpolation: every texel gathered)."""
    if interp is None:
        return None
    texels = disagreeing(interp, *b.last.at_points, rejected)
    if not len(texels):
        return None
    run = make(rt, job.subset(texels, seed=job.seed + SEED_OFFSET), bvh, None)
    record = run.record(lit=lit)
    at = e_direct[texels]
    last = run.bounce(record, b.radiosity, at, vector=job.directional)
    first = run.bounce(record, np.zeros_like(b.radiosity), at) if b.count else last
    run.release(record)
    tail = (b.irradiance - b.last.irradiance)[texels]
    return Regathered(texels, last.irradiance + tail, first.irradiance, last.variance,
                      last.vector, record.rays)
