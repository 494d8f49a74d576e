"""The texture-atlas GI bake (paper §6): settings, plan, passes, the pipeline and its result.

    from gi.bake import BakeSettings, bake
    result = bake(rt, scene, BakeSettings(directions=256))

The names load on first use (PEP 562), so a module that needs only gi.bake.cache or
gi.bake.result (the viewer, through the bake folder) does not import the pipeline and SciPy.
"""

from importlib import import_module

_WHERE = {"bake": "gi.bake.pipeline", "BakeResult": "gi.bake.result",
          "BakeSettings": "gi.bake.settings"}

__all__ = ["BakeResult", "BakeSettings", "bake"]


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'gi.bake' has no attribute {name!r}")
