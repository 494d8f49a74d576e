"""gi: precomputed diffuse global illumination on OpenCL.

SH irradiance environment maps (paper §4-5): `gi.sh.tables`, `gi.sh.project`,
`gi.sh.irradiance`, `gi.sh.window`; the OpenCL runtime is `gi.core.runtime`.
"""

__gi_toolkit__ = True  # lets the entry points tell this package from PyGObject's `gi`
__version__ = "0.1.0"

from gi.core.errors import GiError  # noqa: E402
from gi.core.runtime import get_runtime, list_devices  # noqa: E402
from gi.envmap.layout import Layout  # noqa: E402

__all__ = ["GiError", "Layout", "get_runtime", "list_devices"]
