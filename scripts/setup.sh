#!/usr/bin/env bash
# Create .venv (Python >= 3.11) and install gi with its test extras; quick when up to date.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-}"
if [ -z "$PY" ]; then
  for c in python3.11 python3.12 python3.13 python3; do
    if command -v "$c" >/dev/null && "$c" -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
      PY="$c"; break
    fi
  done
fi
[ -n "$PY" ] || { echo "gi setup: Python 3.11 or newer is needed (set PYTHON=...)" >&2; exit 1; }
stamp=".venv/.gi-installed-$(sha256sum pyproject.toml | cut -c1-16)"
if [ ! -f "$stamp" ]; then
  [ -x .venv/bin/python ] || "$PY" -m venv .venv
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e ".[test]"
  rm -f .venv/.gi-installed-* .venv/.gi-cpu-*
  touch "$stamp"
fi
# PoCL 3.0's LLVM 14 cannot compile for an x86 CPU newer than it (AMD's Zen 5): there Intel's
# CPU runtime, from the package registry, stands in (scripts/demo.sh and test.sh read the mark).
# Checked once per CPU, not per install: a .venv kept between machines (a CI cache) meets new CPUs
cpu="$( { uname -m; grep -E '^(vendor_id|cpu family|model|model name)[[:space:]]*:' /proc/cpuinfo \
  2>/dev/null | sort -u || true; } | sha256sum | cut -c1-16)"
if [ ! -f ".venv/.gi-cpu-$cpu" ]; then
  rm -f .venv/.gi-cpu-* .venv/.gi-pocl-unusable
  if .venv/bin/python -c 'import sys; from gi.core.runtime import cannot_compile, list_devices
sys.exit(not all(cannot_compile(d) for d in list_devices()))' 2>/dev/null; then
    echo "gi setup: PoCL cannot compile for this CPU: installing Intel's CPU OpenCL runtime" >&2
    # a failed install is tried again on the next run
    bash scripts/intel_opencl.sh && touch .venv/.gi-pocl-unusable ".venv/.gi-cpu-$cpu"
  else
    touch ".venv/.gi-cpu-$cpu"
  fi
fi
# gi's own modules compiled to bytecode, as pip does for a wheel: where PYTHONDONTWRITEBYTECODE is
# set (CI images, this workplace) every command would compile all of them again (0.14 s a start);
# Python reads bytecode either way, and a module edited since is compiled afresh, as without it
.venv/bin/python -m compileall -q -j 0 gi viewer gi_entry.py >/dev/null
# the web page's three.js and the glTF validator the tests run: npm, pinned in web/package-lock.json,
# into web/node_modules (scripts/vendor_three.py copies the page's three.js modules from there into
# gi's package data)
if command -v npm >/dev/null; then
  web_stamp="web/node_modules/.gi-installed-$(sha256sum web/package-lock.json | cut -c1-16)"
  if [ ! -f "$web_stamp" ]; then
    npm ci --prefix web --no-audit --no-fund --loglevel=error >/dev/null
    touch "$web_stamp"
  fi
else
  echo "gi setup: no npm: gi-bake web and the glTF validator's tests need Node.js with npm" >&2
fi
