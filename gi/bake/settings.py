"""`BakeSettings`: every knob of a bake, checked where it enters.

Errors name the field (`BakeSettings.directions = 0: ...`); the CLI shows the flag that sets it
(gi/cli/options.py holds the one table of fields and flags).
"""

from __future__ import annotations

from dataclasses import dataclass

from gi.atlas.uv import DEFAULT_RESOLUTION, UVSettings
from gi.bake.gather import ESTIMATORS
from gi.bake.peel import PeelSettings
from gi.bake.sparse import MAX_SPACING
from gi.core.errors import SettingError
from gi.sh.lightmap import MODES as DIRECTIONAL_MODES
from gi.trace.shadow_map import ShadowMapSettings

SHADOW_METHODS = ("rays", "map")
VISIBILITY_METHODS = ("rays", "peel")
MAX_DIRECTIONS = 65536
DEFAULT_MAX_RAYS = 10**11  # about 8 h on a 2-core CPU at 3.5 Mrays/s, minutes on a big GPU
MAX_SHADOW_SAMPLES = 4096
MAX_SEED = 2**31 - 1  # seeds are mixed into 32-bit hashes in the kernels


@dataclass(frozen=True)
class BakeSettings:
    texel_density: float | None = None
    resolution: int = DEFAULT_RESOLUTION
    padding: int = 2
    directions: int = 512
    bounces: int | str = "auto"  # auto: until the next bounce adds less than `tolerance`
    estimator: str = "cosine"  # or "uniform", the paper's eq. 11
    # area-light samples per texel; None: one per LIGHT_SHARE directions (gi.bake.passes)
    light_samples: int | None = None
    # points of the directly lit surfaces a texel's gather draws by power (gi.bake.lit); None:
    # one per LIT_SHARE directions
    lit_samples: int | None = None
    # the gather at every s-th texel where E is smooth (gi.bake.sparse): a power of two, 1 for
    # every texel, auto for the planner's choice
    indirect_spacing: int | str = "auto"
    seed: int = 1
    tolerance: float = 1e-3  # for auto bounces
    max_bounces: int = 1000  # auto: albedo 0.99 needs ~230 to meet 1e-3
    env_lmax: int | None = None  # SH band limit of an unoccluded environment (None: the plan's)
    shadows: str = "rays"  # or "map": directional lights through a depth-buffer shadow map
    # shadow rays (or shadow-map taps) per punctual light over each texel's footprint (and a
    # sun's disc), where its first SHADOW_PROBES disagree; 1: one ray from the sample point, or
    # one lookup (a stepped, hard edge).
    # 128, not 32: on builtin:room 512² the sun patch's edge texels read 1.8% rms of the sun
    # off a bake of 4096 (the dashes along its edges), 0.82% at 128, for +0.05 s of its
    # direct pass (only edge texels cast them; docs/bench-flip.md)
    shadow_samples: int = 128
    shadow_map_resolution: int = 2048
    shadow_bias: float = 0.5  # map pixels
    shadow_pcf: int = 1  # filter radius in map pixels
    visibility: str = "rays"  # or "peel": the gather by depth separation (paper §6.3)
    peel_resolution: int = 256
    peel_layers: int = 64
    leak_guard: bool = True  # reject texels whose sample point is inside geometry
    stitch: bool = True  # make the lightmap agree across smooth UV seams (gi.atlas.seams)
    denoise: bool = False  # OIDN's lightmap filter, chart by chart (gi.bake.denoise)
    # directional lightmaps (gi.sh.lightmap): none, sh (L1 SH per colour) or monosh (L0 per
    # colour and the L1 of luminance)
    directional: str = "none"
    max_rays: int = DEFAULT_MAX_RAYS  # a bake that would cast more is refused before it starts

    def check(self) -> "BakeSettings":
        def bad(name: str, requirement: str):
            return SettingError(f"BakeSettings.{name}", getattr(self, name), requirement)

        if self.directions < 1:
            raise bad("directions", "at least 1 gather direction")
        if self.directions > MAX_DIRECTIONS:
            raise bad("directions", f"absurd: use at most {MAX_DIRECTIONS}")
        if self.bounces != "auto" and (not isinstance(self.bounces, int)
                                       or not 0 <= self.bounces <= self.max_bounces):
            raise bad("bounces", f"a whole number 0..{self.max_bounces} or auto")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not (
                0 <= self.seed <= MAX_SEED):
            raise bad("seed", f"a whole number 0..{MAX_SEED}")
        if self.estimator not in ESTIMATORS:
            raise bad("estimator", "use cosine or uniform")
        if self.light_samples is not None and not 0 <= self.light_samples <= MAX_DIRECTIONS:
            raise bad("light_samples", f"a whole number 0..{MAX_DIRECTIONS}")
        if self.lit_samples is not None and (
                isinstance(self.lit_samples, bool) or not isinstance(self.lit_samples, int)
                or not 0 <= self.lit_samples <= MAX_DIRECTIONS):
            raise bad("lit_samples", f"a whole number 0..{MAX_DIRECTIONS}")
        sp = self.indirect_spacing
        if sp != "auto" and (isinstance(sp, bool) or not isinstance(sp, int) or sp < 1
                             or sp > MAX_SPACING or sp & (sp - 1)):
            raise bad("indirect_spacing", f"a power of two 1..{MAX_SPACING} (1: every texel) "
                      "or auto")
        if not 0 < self.tolerance < 1:
            raise bad("tolerance", "must be in (0, 1)")
        if self.env_lmax is not None and not 0 <= self.env_lmax <= 8:
            raise bad("env_lmax", "the SH band limit is 0..8")
        if isinstance(self.max_rays, bool) or not isinstance(self.max_rays, int) or \
                self.max_rays < 1:
            raise bad("max_rays", "a whole number of rays >= 1")
        if isinstance(self.shadow_samples, bool) or not isinstance(self.shadow_samples, int) \
                or not 1 <= self.shadow_samples <= MAX_SHADOW_SAMPLES:
            raise bad("shadow_samples", f"a whole number 1..{MAX_SHADOW_SAMPLES}")
        if self.shadows not in SHADOW_METHODS:
            raise bad("shadows", "use rays or map")
        self.shadow_map_settings().check()
        if self.directional not in DIRECTIONAL_MODES:
            raise bad("directional", "use none, sh or monosh")
        if self.visibility not in VISIBILITY_METHODS:
            raise bad("visibility", "use rays or peel")
        self.peel_settings().check()
        self.uv_settings()
        return self

    def peel_settings(self) -> PeelSettings:
        return PeelSettings(self.peel_resolution, self.peel_layers)

    def shadow_map_settings(self) -> ShadowMapSettings:
        return ShadowMapSettings(self.shadow_map_resolution, self.shadow_bias, self.shadow_pcf)

    def uv_settings(self) -> UVSettings:
        return UVSettings(self.texel_density, self.resolution, self.padding).check()
