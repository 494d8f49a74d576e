#!/usr/bin/env bash
# gi's kernels under Oclgrind (Debian's `oclgrind`: an OpenCL 1.2 device that interprets every
# kernel and checks each memory access): small bakes that run every kernel of the bake, the
# probes and the SH tools, and a failure on any out-of-bounds or read-only-buffer access, data
# race or API error Oclgrind reports. Not part of CI (minutes on 2 cores). Its experimental
# uninitialised-value checker (OCLGRIND_UNINITIALIZED) is left off: it does not count
# clEnqueueFillBuffer as a write, so it flags atlas_cover's atomics on the zero-filled key
# buffer and everything atlas_resolve reads through it (710 reports on the Cornell box, none
# in any other kernel).
#
#     sudo apt-get install oclgrind && bash scripts/oclgrind_check.sh
#
# Oclgrind 21.10 has no llvm.bitreverse (what clang makes of sampling.cl's bit reversal at -O),
# so its kernels are built with -cl-opt-disable, into a kernel cache of their own.
set -uo pipefail
cd "$(dirname "$0")/.."
ICD=/usr/lib/oclgrind/liboclgrind-rt-icd.so
[ -f "$ICD" ] || { echo "oclgrind_check: no $ICD: apt-get install oclgrind" >&2; exit 2; }
PY=.venv/bin/python
[ -x "$PY" ] || { echo "oclgrind_check: run scripts/setup.sh first" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/vendors"
echo "$ICD" > "$work/vendors/oclgrind.icd"
export OCL_ICD_VENDORS="$work/vendors" GI_DEVICE=oclgrind GI_CACHE_DIR="$work/cache" \
  XDG_CACHE_HOME="$work/xdg" OCLGRIND_DATA_RACES=1 OCLGRIND_BUILD_OPTIONS=-cl-opt-disable
status=0
check() {  # check NAME ARGS...: gi-bake ARGS under Oclgrind, clean or not
  local name=$1; shift
  run_checked "$name" "$PY" -m gi "$@"
}
run_checked() {  # run_checked NAME COMMAND...: COMMAND under Oclgrind, clean or not
  local name=$1; shift
  local t0=$SECONDS
  "$@" >"$work/$name.log" 2>&1
  local rc=$?
  local found
  local reports="^(Invalid|Uninitiali[sz]ed|Data race|Oclgrind - OpenCL runtime error|OCLGRIND)"
  found=$(grep -cE "$reports" "$work/$name.log")
  if [ "$rc" -ne 0 ] || [ "$found" -ne 0 ]; then
    echo "oclgrind_check: $name: exit $rc, $found reports:" >&2
    grep -E -A4 "$reports" "$work/$name.log" | head -40 >&2
    tail -3 "$work/$name.log" >&2
    status=1
  else
    echo "oclgrind_check: $name: clean ($((SECONDS - t0)) s)"
  fi
}
# the area light, MIS and the dense gather; the sun's soft shadows, a sky, the sparse gather
# and the leak guard; a shadow map and depth separation; the SH tables and projection
check cornell bake builtin:cornell --resolution 8 --directions 2 --bounces 1 --no-preview \
  --quiet --indirect-spacing 1 -o "$work/cornell"
# the box under a sun and a sky too: no dynamic mesh, so no probes (the interpreter takes
# minutes for a probe's capture: kernels/capture.cl is the one kernel not checked here)
printf '%s\n' 'scene = "builtin:cornell"' '[sun]' 'elevation = 60' 'azimuth = 180' \
  'irradiance = 1000' '[environment]' 'constant = [1, 1, 1]' > "$work/sunny.toml"
check sunny bake "$work/sunny.toml" --resolution 16 --directions 2 --bounces 1 --no-preview \
  --quiet -o "$work/sunny"
check methods bake "$work/sunny.toml" --resolution 16 --directions 2 --bounces 1 --no-preview \
  --quiet --shadows map --shadow-map-resolution 64 --visibility peel --peel-resolution 16 \
  --peel-layers 8 -o "$work/methods"
# lit-surface samples aimed at a sunlit floor and through the sky's opening (gi.bake.openings):
# tests/bake/test_lit.py's box with a skylight, under a sun straight down, its floor white
PYTHONPATH=tests/bake:tests run_checked lit "$PY" -c "import numpy as np
from test_lit import skylight_scene
from gi.bake import BakeSettings, bake
from gi.core.runtime import get_runtime
from gi.scene.model import Light, Material
scene = skylight_scene()
scene.materials.append(Material('white', np.full(3, 0.8), np.zeros(3)))
scene.meshes[0].material = 1
scene.lights = [Light('directional', np.ones(3), 1000.0, np.zeros(3), np.array([0, -1.0, 0]))]
r = bake(get_runtime(), scene, BakeSettings(resolution=32, directions=4, lit_samples=4,
                                            bounces=1, indirect_spacing=1))
assert r.lit is not None and r.lit.texels > 0 and len(r.lit.cell_of) > 1, 'both kinds drawn'"
"$PY" -c "import sys, numpy as np; from gi.core.fileio import write_exr
y = np.linspace(0, 1, 16)[:, None, None]
write_exr(sys.argv[1], np.broadcast_to(np.float32(0.2) + y * [1, 0.5, 0.25], (16, 32, 3)))" \
  "$work/sky.exr"
check sh sh "$work/sky.exr" --lmax 2 --method table --alm numeric --alm-size 8 -o "$work/sh"
check sh-window sh "$work/sky.exr" --lmax 4 --window auto -o "$work/sh-window"
exit $status
