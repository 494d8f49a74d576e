"""Shared fixtures: one OpenCL runtime (PoCL on the CPU in CI) and a private kernel cache."""

import os
import tempfile

import pytest

# Kernel binaries and tables go to a throw-away cache, so tests never depend on a user's.
os.environ.setdefault("GI_CACHE_DIR", tempfile.mkdtemp(prefix="gi-test-cache-"))


@pytest.fixture(scope="session")
def rt():
    from gi.core.runtime import get_runtime

    return get_runtime()
