#!/usr/bin/env bash
# ctest examples/installed_package: install the built tree into a temporary
# prefix, build the example program against it with find_package(tripose)
# (nothing from the source tree on its include path), and run it.
# Usage: installed_package.sh BUILD_DIR EXAMPLE_SOURCE_DIR
set -euo pipefail
build=$1
example=$2
work=$(mktemp -d /tmp/tripose_installed_XXXXXX)
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" >"$work/install.log"
test -f "$work/prefix/include/tripose/tripose.h"
test -f "$work/prefix/lib/cmake/tripose/tripose-config.cmake"
# Internal headers are not installed.
if find "$work/prefix/include" -name '*_testing.h' | grep -q .; then echo "internal headers installed"; exit 1; fi
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
cmake -S "$example" -B "$work/ex" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$work/prefix" \
  >"$work/configure.log" || { cat "$work/configure.log"; exit 1; }
cmake --build "$work/ex" >"$work/build.log" 2>&1 || { cat "$work/build.log"; exit 1; }
"$work/ex/calibrate_triangulate"
