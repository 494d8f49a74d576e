"""The one way tests run gi's command lines: `gi-bake` and `gi-view` in a child process, as a
user would, with their output captured."""

import subprocess
import sys

DEFAULT_TIMEOUT_S = 600  # a hang fails the test instead of stalling the suite


def run_gi(*args, timeout: float = DEFAULT_TIMEOUT_S, **kwargs) -> subprocess.CompletedProcess:
    """`gi-bake ARGS...` (as `python -m gi`)."""
    return subprocess.run([sys.executable, "-m", "gi", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, **kwargs)


def run_view(*args, timeout: float = DEFAULT_TIMEOUT_S, **kwargs) -> subprocess.CompletedProcess:
    """`gi-view ARGS...` through its console entry point."""
    return subprocess.run([sys.executable, "-c", "import gi_entry; gi_entry.view()",
                           *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          **kwargs)


def run_entry(*args, timeout: float = DEFAULT_TIMEOUT_S, **kwargs) -> subprocess.CompletedProcess:
    """`gi-bake ARGS...` through its console entry point (gi_entry), not `python -m gi`."""
    return subprocess.run([sys.executable, "-c", "import gi_entry; gi_entry.bake()",
                           *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          **kwargs)
