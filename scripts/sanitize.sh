#!/usr/bin/env bash
# ASan + UBSan build of every layer that does not need LibTorch (core,
# geometry, calib, io, synth, pipeline without learn), then its whole ctest
# suite. LibTorch itself is not instrumented, so the learn layer is left out
# of this build; its tests run in the normal build.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${TRIPOSE_SAN_BUILD_DIR:-build-asan}
start=$(date +%s)
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTRIPOSE_SANITIZE=ON \
  -DTRIPOSE_WITH_TORCH=OFF -DTRIPOSE_BUILD_BENCHMARKS=OFF >"$BUILD.cmake.log" 2>&1 || { cat "$BUILD.cmake.log"; exit 1; }
cmake --build "$BUILD" -j "${TRIPOSE_JOBS:-$(nproc)}"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir "$BUILD" --output-on-failure -j 2 ${TRIPOSE_SAN_TESTS:+-R "$TRIPOSE_SAN_TESTS"}
echo "[sanitize] ASan+UBSan suite took $(( $(date +%s) - start ))s"
