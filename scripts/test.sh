#!/usr/bin/env bash
# The test suite on a fresh machine: set up, then pytest on PoCL (extra arguments pass through).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# tests in parallel (pytest-xdist), one worker a core, at most 4: most tests wait on process start-up,
# kernel builds and the unwrapper as much as on the kernels, so two cores run two at once
exec .venv/bin/python -m pytest -n auto --maxprocesses 4 "$@"
