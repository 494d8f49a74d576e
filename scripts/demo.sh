#!/usr/bin/env bash
# The main job on a fresh machine: set up, then `gi-bake demo` (extra arguments pass through).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
bash "$here/scripts/setup.sh"
exec "$here/.venv/bin/gi-bake" demo "$@"
