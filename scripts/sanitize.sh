#!/usr/bin/env bash
# ASan + UBSan build of the whole project, then its whole ctest suite.
#
#   scripts/sanitize.sh            (build dir: build-asan-torch)
#
# Every layer is instrumented, the learn layer and the train/infer/demo
# commands included; LibTorch, OpenCV, Ceres and OpenBLAS themselves are
# Debian's uninstrumented libraries, so bugs inside them are only seen where
# they touch memory that tripose allocated. Leak reports from those libraries'
# one-time allocations are suppressed (scripts/lsan.supp); tripose's are not.
# -O1 -g1 (not the release -O3): a third of the compile time, line numbers in
# the reports.
# Environment: TRIPOSE_SAN_BUILD_DIR, TRIPOSE_SAN_TORCH=OFF (leave LibTorch out),
#   TRIPOSE_SAN_TESTS (a ctest -R filter), TRIPOSE_JOBS.
set -euo pipefail
cd "$(dirname "$0")/.."
TORCH=${TRIPOSE_SAN_TORCH:-ON}
BUILD=${TRIPOSE_SAN_BUILD_DIR:-build-asan-torch}
[ "$TORCH" = ON ] || BUILD=${TRIPOSE_SAN_BUILD_DIR:-build-asan}
start=$(date +%s)
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS="-O1 -g1" -DTRIPOSE_SANITIZE=ON \
  -DTRIPOSE_WITH_TORCH="$TORCH" -DTRIPOSE_BUILD_BENCHMARKS=OFF >"$BUILD.cmake.log" 2>&1 || { cat "$BUILD.cmake.log"; exit 1; }
cmake --build "$BUILD" -j "${TRIPOSE_JOBS:-$(nproc)}"
built=$(date +%s)
echo "[sanitize] build took $(( built - start ))s"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export LSAN_OPTIONS=suppressions=$PWD/scripts/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir "$BUILD" --output-on-failure -j 2 ${TRIPOSE_SAN_TESTS:+-R "$TRIPOSE_SAN_TESTS"}
echo "[sanitize] ASan+UBSan suite took $(( $(date +%s) - built ))s (build $(( built - start ))s)"
