"""Shared fixtures: one OpenCL runtime (PoCL on the CPU in CI) and a private kernel cache."""

import atexit
import os
import shutil
import tempfile

import pytest

# Kernel binaries and tables go to a throw-away cache, so tests never depend on a user's; it
# goes when the process that made it ends (about 100 MB a run, which filled a disk when kept)
if "GI_CACHE_DIR" not in os.environ:
    os.environ["GI_CACHE_DIR"] = tempfile.mkdtemp(prefix="gi-test-cache-")
    atexit.register(shutil.rmtree, os.environ["GI_CACHE_DIR"], True)


@pytest.fixture(scope="session")
def rt():
    from gi.core.runtime import get_runtime

    return get_runtime()
