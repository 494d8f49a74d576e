"""gi: precomputed diffuse global illumination on OpenCL.

SH irradiance environment maps (paper §4-5): `gi.sh.tables`, `gi.sh.project`,
`gi.sh.irradiance`, `gi.sh.window`; the OpenCL runtime is `gi.core.runtime`.
"""

__gi_toolkit__ = True  # lets the entry points tell this package from PyGObject's `gi`
__version__ = "0.1.0"

__all__ = ["GiError", "Layout", "get_runtime", "list_devices"]
_HOMES = {"GiError": "gi.core.errors", "get_runtime": "gi.core.runtime",
          "list_devices": "gi.core.runtime", "Layout": "gi.envmap.layout"}


def __getattr__(name: str):
    """The top-level names, imported when first used (PEP 562): `python -m gi` reaches its
    entry point, and its Ctrl-C handling, before numpy and OpenCL load."""
    if name in _HOMES:
        import importlib

        return getattr(importlib.import_module(_HOMES[name]), name)
    raise AttributeError(f"module 'gi' has no attribute {name!r}")
