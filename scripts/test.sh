#!/usr/bin/env bash
# The test suite on a fresh machine: set up, then pytest on PoCL (extra arguments pass through).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# where PoCL cannot compile for this CPU (scripts/setup.sh), the tests run on Intel's CPU runtime,
# and the second implementation's pass below would repeat them
if [ -f .venv/.gi-pocl-unusable ]; then
  echo "gi test: PoCL cannot compile for this CPU: the tests run on Intel's CPU OpenCL runtime" >&2
  . .venv/intel-opencl.env
  export GI_SECOND_OPENCL=0
fi
# the browser tests' Chromium: Debian's package (Playwright's own browser download is not reachable)
if ! command -v chromium >/dev/null && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "gi test: installing Debian's chromium for the browser tests" >&2
  apt-get install -y -qq chromium >/dev/null 2>&1 ||
    { apt-get update -qq >/dev/null && apt-get install -y -qq chromium >/dev/null; }
fi
# tests in parallel (pytest-xdist), one worker a core, at most 4: most tests wait on process start-up,
# kernel builds and the unwrapper as much as on the kernels, so two cores run two at once;
# loadgroup keeps a marked module's tests on one worker, where its fixtures are made once
.venv/bin/python -m pytest -n auto --maxprocesses 4 --dist loadgroup "$@"
# then the tests that run gi's kernels (SH, tracing, environment maps, the bake, the probes) on a
# second OpenCL implementation, Intel's CPU runtime, where it installs from the package registry
# (x86-64 Linux); PoCL stays the default everywhere else. Only for a whole run (flags, no test
# paths or -k); GI_SECOND_OPENCL=0 leaves it out.
for a in "$@"; do case "$a" in -k|-m|-*::*|[!-]*) exit 0 ;; esac; done
[ "${GI_SECOND_OPENCL:-1}" = 1 ] && [ "$(uname -sm)" = "Linux x86_64" ] || exit 0
if bash scripts/intel_opencl.sh 2>/dev/null; then
  . .venv/intel-opencl.env
  echo "gi test: the kernel, bake and probe tests again on Intel's CPU OpenCL runtime" >&2
  GI_DEVICE="intel(r) opencl" exec .venv/bin/python -m pytest -n auto --maxprocesses 4 --dist loadgroup \
    -p no:cacheprovider "$@" tests/sh tests/trace tests/envmap tests/bake tests/probes
else
  echo "gi test: Intel's CPU OpenCL runtime did not install here: PoCL alone" >&2
fi
