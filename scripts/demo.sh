#!/usr/bin/env bash
# The main job on a fresh machine: set up, then `gi-bake demo` (extra arguments pass through).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
bash "$here/scripts/setup.sh"
# where PoCL cannot compile for this CPU, Intel's CPU runtime (scripts/setup.sh)
if [ -f "$here/.venv/.gi-pocl-unusable" ]; then . "$here/.venv/intel-opencl.env"; fi
exec "$here/.venv/bin/gi-bake" demo "$@"
