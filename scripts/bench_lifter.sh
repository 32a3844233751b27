#!/usr/bin/env bash
# Lifter throughput, C++ (tripose bench lifter) against the same network in
# Debian's python3-torch, in one run. Extra flags go to
# scripts/bench_lifter_vs_pytorch.py (see --help there), e.g.
#   scripts/bench_lifter.sh --hidden 1024 --batch 64 --threads 2
# Environment: TRIPOSE_BIN=path/to/tripose (default: build-learn/tripose, then build/tripose).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
bin="${TRIPOSE_BIN:-}"
if [ -z "$bin" ]; then
  for cand in "$root/build-learn/tripose" "$root/build/tripose"; do
    if [ -x "$cand" ]; then bin="$cand"; break; fi
  done
fi
if [ -z "$bin" ]; then
  echo "bench_lifter.sh: no tripose binary with LibTorch found; build one (cmake -DTRIPOSE_WITH_TORCH=ON) or set TRIPOSE_BIN" >&2
  exit 1
fi
if ! /usr/bin/python3 -c "import torch" 2>/dev/null; then
  echo "bench_lifter.sh: /usr/bin/python3 cannot import torch; install python3-torch (scripts/install_deps.sh)" >&2
  exit 1
fi
exec /usr/bin/python3 "$here/bench_lifter_vs_pytorch.py" --tripose "$bin" --python /usr/bin/python3 "$@"
