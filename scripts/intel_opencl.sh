#!/usr/bin/env bash
# Intel's CPU OpenCL runtime beside PoCL, from the package registry, for scripts/bench_opencl.py
# and for running the tests on a second OpenCL implementation (not a dependency of gi):
#
#   bash scripts/intel_opencl.sh            # installs into .venv, writes .venv/intel-opencl.env
#   . .venv/intel-opencl.env                # then: GI_DEVICE="intel(r) opencl" gi-bake ...
#
# The wheels put libintelocl.so under .venv/lib but their ICD file names a build machine's
# path, so an ICD file naming the installed library goes into .venv/etc/OpenCL/gi-vendors.
set -euo pipefail
cd "$(dirname "$0")/.."
# pinned: where the whole suite runs on it (a CPU PoCL cannot compile for, scripts/setup.sh),
# tests/data/bake_digests.json holds its bit-exact outputs, which another release may round
# differently
.venv/bin/python -m pip install --quiet intel-opencl-rt==2026.2.1 intel-cmplr-lib-rt==2026.2.1 \
  tbb==2023.2.0
lib="$(pwd)/.venv/lib"
[ -f "$lib/libintelocl.so" ] || { echo "intel_opencl: no $lib/libintelocl.so after install" >&2; exit 1; }
mkdir -p .venv/etc/OpenCL/gi-vendors
echo "$lib/libintelocl.so" > .venv/etc/OpenCL/gi-vendors/intel-cpu.icd
cat > .venv/intel-opencl.env <<EOT
export LD_LIBRARY_PATH="$lib\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}"
export OCL_ICD_VENDORS="$(pwd)/.venv/etc/OpenCL/gi-vendors"
EOT
echo "Intel's OpenCL runtime installed: . .venv/intel-opencl.env, then gi-bake devices" >&2
