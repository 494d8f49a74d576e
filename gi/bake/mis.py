"""Multiple importance sampling of emissive surfaces (Veach 1997; pbrt-v4's light sampling is
the model): two strategies see every emitter, and each sample is weighted by the power
heuristic so that together they count it once.

- light samples (kernels/direct.cl): `light_samples` points per texel, stratified over the
  emitters by power and over each one's area; pdf p_l = pdf_A(y) d^2 / cos_y, with
  pdf_A(y) = luminance(Le) x sides / total power, a function of the point alone;
- gather samples (kernels/gather.cl): the record's directions that land on an emitter; pdf
  p_b = cos_x / pi (cosine) or 1 / 4 pi (uniform). The record keeps d^2 / cos_y of every hit,
  so the weight needs no new ray: trace once, bounce many still holds.

w_l = (N_l p_l)^2 / ((N_l p_l)^2 + (N_b p_b)^2) and w_b = 1 - w_l for the same direction. Small
emitters are found by light samples (w_l -> 1), large and near ones by the gather (w_b -> 1),
where light sampling by area has the 1/d^2 spikes that made single texels of a closed glowing
box 35% off. The weights assume the first bake's counts (N_l, N_b) ever after: gi.bake.adaptive's
rounds add samples of both in that ratio, and weights need only sum to one to stay unbiased.
Depth separation (paper §6.3) keeps no hit distance: there the light samples count emitters
alone, as before MIS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gi.atlas.dilate import gutter_rings
from gi.atlas.raster import Atlas
from gi.bake.direct import Emitters
from gi.bake.gather import ESTIMATORS


@dataclass(frozen=True)
class MIS:
    """The sample counts and gather estimator the weights assume."""

    light_samples: int  # N_l
    directions: int  # N_b
    estimator: str  # the gather's: cosine or uniform

    @property
    def sampling(self) -> int:
        """The estimator as the kernels' sampling mode (kernels/sampling.cl's SAMPLING_)."""
        return ESTIMATORS[self.estimator]


def weighs_emitters(plan_gather: bool, area_lights: bool, visibility: str,
                    emitter_count: int) -> bool:
    """Whether a bake weighs emitters by MIS: the gather traces rays (depth separation keeps
    no hit distance) and there are area lights that the direct pass samples."""
    return plan_gather and visibility == "rays" and emitter_count > 0 and area_lights


def emitter_atlases(atlas: Atlas, em: Emitters, padding: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """((H*W, 3) emitted radiance Le, (H*W,) a light sample's area pdf) over the atlas, gutters
    dilated as the radiosity's are (a gather sample may land in a gutter)."""
    h, w = atlas.layout.height, atlas.layout.width
    mask = atlas.mask
    pdf = np.zeros((h, w, 1), np.float32)
    pdf[mask, 0] = em.tri_pdf[atlas.triangle[mask]]
    gutter = gutter_rings(mask, padding)
    emission, pdf = gutter.dilate(atlas.emission), gutter.dilate(pdf)
    return (np.ascontiguousarray(emission.reshape(-1, 3), np.float32),
            np.ascontiguousarray(pdf.reshape(-1), np.float32))
