#!/usr/bin/env bash
# The test suite on a fresh machine: set up, then pytest on PoCL (extra arguments pass through).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# the browser tests' Chromium: Debian's package (Playwright's own browser download is not reachable)
if ! command -v chromium >/dev/null && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "gi test: installing Debian's chromium for the browser tests" >&2
  apt-get install -y -qq chromium >/dev/null 2>&1 ||
    { apt-get update -qq >/dev/null && apt-get install -y -qq chromium >/dev/null; }
fi
# tests in parallel (pytest-xdist), one worker a core, at most 4: most tests wait on process start-up,
# kernel builds and the unwrapper as much as on the kernels, so two cores run two at once;
# loadgroup keeps a marked module's tests on one worker, where its fixtures are made once
exec .venv/bin/python -m pytest -n auto --maxprocesses 4 --dist loadgroup "$@"
