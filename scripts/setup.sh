#!/usr/bin/env bash
# One command from a fresh Debian 12 machine: install the Debian packages,
# build TriPose in Release, and run the main job on built-in data
# (`tripose demo`). Environment:
#   TRIPOSE_BUILD_DIR  build folder (default: build)
#   TRIPOSE_JOBS       parallel build jobs (default: number of cores)
#   TRIPOSE_DEMO_ARGS  extra flags for `tripose demo` (e.g. --quick)
#   TRIPOSE_SKIP_DEMO  set to 1 to only install and build
#   TRIPOSE_WITH_TORCH ON (default) or OFF: build the LibTorch learning layer
#   TRIPOSE_WERROR     ON: compiler warnings are errors (CI sets it)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD=${TRIPOSE_BUILD_DIR:-build}
JOBS=${TRIPOSE_JOBS:-$(nproc)}

t0=$(date +%s)
bash scripts/install_deps.sh
t1=$(date +%s)
bash scripts/vendor_web.sh
bash scripts/vendor_models.sh
# The learning layer needs LibTorch (Debian's libtorch-dev, CPU);
# TRIPOSE_WITH_TORCH=OFF builds everything else only (no train/infer/bench).
TORCH=${TRIPOSE_WITH_TORCH:-ON}
echo "[setup] configuring ($BUILD, Release, TRIPOSE_WITH_TORCH=$TORCH)"
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DTRIPOSE_WITH_TORCH="$TORCH" \
  -DTRIPOSE_WERROR="${TRIPOSE_WERROR:-OFF}" >"$BUILD.cmake.log" 2>&1 || { cat "$BUILD.cmake.log"; exit 1; }
echo "[setup] building with $JOBS jobs"
cmake --build "$BUILD" -j "$JOBS"
t2=$(date +%s)
echo "[setup] build took $((t2 - t1))s"
if [ "${TRIPOSE_SKIP_DEMO:-0}" != "1" ]; then
  echo "[setup] running: $BUILD/tripose demo --out demo_out ${TRIPOSE_DEMO_ARGS:-}"
  # shellcheck disable=SC2086
  "$BUILD/tripose" demo --out demo_out ${TRIPOSE_DEMO_ARGS:-}
fi
t3=$(date +%s)
echo "[setup] done: install $((t1 - t0))s, build $((t2 - t1))s, demo $((t3 - t2))s"
