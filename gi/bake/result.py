"""`BakeResult`: everything a bake made (gi.bake.pipeline.bake), as plain arrays: the
per-texel E and its parts, their variances and calibration, what each pass cost, and the final
images (gi.bake.post) that gi.output writes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gi.atlas.dilate import gutter_rings
from gi.atlas.raster import Atlas
from gi.bake.calibrate import UNCALIBRATED, Calibration
from gi.bake.passes import BakeJob
from gi.bake.plan import Plan
from gi.bake.post import Lightmaps, atlas_image
from gi.bake.samples import Samples
from gi.bake.settings import BakeSettings
from gi.bake.sparse import Interpolation
from gi.scene.model import Scene
from gi.trace.bvh import BVH
from gi.bake.lit import LitSurfaces
from gi.trace.shadow_map import ShadowMaps


@dataclass
class BakeResult:
    """Everything the bake made; `job`, `bvh` and `two_sided` let probes be captured and
    texels refined afterwards (gi.probes, gi.bake.adaptive). Per-texel arrays are as the
    passes made them; `lightmaps` are the final images (gi.bake.post) that gi.output writes."""

    scene: Scene
    atlas: Atlas
    samples: Samples
    settings: BakeSettings
    plan: Plan
    job: BakeJob
    bvh: BVH
    two_sided: np.ndarray  # (F,) uint8 per layout triangle
    tri_pos: np.ndarray  # (F, 3, 3) the layout's triangles' corners
    tri_normal: np.ndarray  # (F, 3, 3) and their shading normals
    irradiance: np.ndarray  # (T, 3) E at each texel sample
    no_bounce: np.ndarray  # (T, 3) E after no indirect bounce: the lights and what the
    # gather sees of the environment and (by MIS) of emitters
    std_error: np.ndarray  # (T,) standard error of E's luminance, calibrated
    # E = lights + gather: the lights' part (lamps, area lights, an analytic environment) and
    # the pair variances of each part's mean (gi.bake.calibrate scales them to the truth),
    # which gi.bake.adaptive refines separately
    lights: np.ndarray  # (T, 3)
    var_lights: np.ndarray  # (T,)
    var_gather: np.ndarray  # (T,)
    bounces_run: int
    converged: bool | None  # auto bounces: whether the tolerance was met
    timings: dict[str, float] = field(default_factory=dict)
    rays: dict[str, int] = field(default_factory=dict)
    reused: list[str] = field(default_factory=list)  # stages taken from the stage cache
    shadow_maps: ShadowMaps | None = None  # --shadows map's maps
    peel_overflow: int = 0  # --visibility peel: depth layers dropped (raise peel_layers)
    rejected: np.ndarray | None = None  # (T,) texels the leak guard rejected
    var_bounces: np.ndarray | float = 0.0  # (T,) what the bounces carry of the gather's noise
    calibration: Calibration = UNCALIBRATED  # the pilot's (gi.bake.calibrate)
    adaptive: dict | None = None  # what gi.bake.adaptive did, for the report
    key: str | None = None  # the stage cache's key of the whole bake (gi.bake.cache.bake_key)
    interpolation: Interpolation | None = None  # where the gather ran (gi.bake.sparse)
    # (n,) texel-sample indices of blended texels gathered at themselves after all
    # (gi.bake.regather); None where none was
    regathered: np.ndarray | None = None
    lightmaps: Lightmaps | None = None  # the final images (None: bake(post=False))
    # directional bakes: (T, 3, 3) the irradiance vector integral L w dw (axis, colour) of
    # `irradiance` (gi.sh.lightmap)
    irradiance_vector: np.ndarray | None = None
    lit: LitSurfaces | None = None  # the lit-surface samples' targets (gi.bake.lit)

    def image(self, values: np.ndarray, dilated: bool = False) -> np.ndarray:
        """(H, W, C) atlas image of per-texel values, its gutters dilated if asked."""
        return atlas_image(self.atlas, self.samples, values,
                           gutter_rings(self.atlas.mask, self.settings.padding)
                           if dilated else None)

    @property
    def gathered_texels(self) -> int:
        """How many texels took their own gather: every one, or the sparse gather's points
        and the texels gathered again after the bounces (gi.bake.regather)."""
        if self.interpolation is None:
            return len(self.samples.texel)
        return len(self.interpolation.points) + \
            (0 if self.regathered is None else len(self.regathered))

    @property
    def radiance(self) -> np.ndarray:
        """(T, 3) outgoing radiance Le + rho E / pi."""
        return self.samples.emission + self.samples.albedo * self.irradiance / np.pi
