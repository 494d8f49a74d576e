"""The one way tests run gi's command lines: `gi-bake` and `gi-view` in a child process, as a
user would, with their output captured."""

import os
import subprocess
import sys
from pathlib import Path

DEFAULT_TIMEOUT_S = 600  # a hang fails the test instead of stalling the suite


def own_stage_cache(folder: Path) -> dict:
    """An environment whose user-level stage cache (gi.bake.cache.shared_cache) is empty, in
    `folder`, its kernel binaries and tables the tests' own (conftest.py's GI_CACHE_DIR): for
    a test of what a bake reuses, which another test's atlas in the shared one would answer."""
    shared = Path(os.environ.get("GI_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "gi"))
    folder.mkdir(parents=True, exist_ok=True)
    for part in ("kernels", "tables"):
        (shared / part).mkdir(parents=True, exist_ok=True)
        if not (folder / part).exists():  # a second bake of the same test: the same cache
            (folder / part).symlink_to(shared / part, target_is_directory=True)
    return dict(os.environ, GI_CACHE_DIR=str(folder))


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


def run_gi_all(arg_lists, timeout: float = DEFAULT_TIMEOUT_S, envs: list[dict] | None = None,
               **kwargs) -> list[subprocess.CompletedProcess]:
    """`gi-bake ARGS...` for each argument list, all at once (child processes mostly wait on
    imports and startup; side by side they finish sooner), in order; `envs`: each one's
    environment."""
    procs = [subprocess.Popen([sys.executable, "-m", "gi", *map(str, args)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=env, **kwargs)
             for args, env in zip(arg_lists, envs or [None] * len(arg_lists))]
    out = []
    for args, p in zip(arg_lists, procs):
        stdout, stderr = p.communicate(timeout=timeout)
        out.append(subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr))
    return out
