"""The texture-atlas GI bake (paper §6): settings, plan, passes, the pipeline and its result.

    from gi.bake import BakeSettings, bake
    result = bake(rt, scene, BakeSettings(directions=256))
"""

from gi.bake.pipeline import bake
from gi.bake.result import BakeResult
from gi.bake.settings import BakeSettings

__all__ = ["BakeResult", "BakeSettings", "bake"]
