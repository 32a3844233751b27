#!/usr/bin/env bash
# Filtering and gap filling (tripose filter, core/filtering.h) on triangulated
# synthetic captures: CMU takes 01_01 and 09_12 on a ring of 4 cameras at
# 50 fps with detector-like noise (2 and 8 px, 10% of observations in
# occlusion runs), self-calibrated and triangulated; then each pose3d_world
# filtered (Butterworth order 4, 6 Hz, zero lag; gaps <= 10 frames filled,
# linear). Scored against the truth by one similarity (scale, rotation,
# translation) per sequence fitted to the UNFILTERED triangulation and
# applied to both, so the filter's effect is not absorbed by the alignment:
# the per-joint error (mm) on the samples both have, and the error of the
# samples the filling added. About 1 minute.
#   bash scripts/bench_filter.sh [BUILD_DIR]
# Environment: OUT (default /tmp/tripose_bench_filter), PYTHON (python3 with numpy).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
TP="$ROOT/${1:-build}/tripose"
[ -x "$TP" ] || { echo "bench_filter: $TP not found; build first" >&2; exit 1; }
SHARED=${TRIPOSE_SHARED_DIR:-$ROOT/../shared}
CMU="$SHARED/data/cmu"
OUT=${OUT:-/tmp/tripose_bench_filter}
PY=${PYTHON:-}
if [ -z "$PY" ]; then
  for cand in python3 /usr/bin/python3; do
    if "$cand" -c "import numpy" 2>/dev/null; then PY=$cand; break; fi
  done
fi
[ -n "$PY" ] || { echo "bench_filter: needs a python3 with numpy (set PYTHON)" >&2; exit 1; }
[ -d "$CMU" ] || { echo "bench_filter: $CMU not found (shared data absent)" >&2; exit 1; }
rm -rf "$OUT"
mkdir -p "$OUT"
for noise in 2 8; do
  cap="$OUT/n$noise"
  "$TP" synth --motion "$CMU/asf_amc/01_01.amc" --motion "$CMU/asf_amc/09_12.amc" --rig ring:4 --noise-px "$noise" \
    --dropouts 0.1 --fps 50 --seed 5 --out "$cap" > /dev/null
  "$TP" calibrate "$cap" --out "$cap.cameras.json" --quiet 2> /dev/null
  "$TP" triangulate "$cap" --cameras "$cap.cameras.json" --out "$cap.tri" --quiet 2> /dev/null
  for seq in 01_01 09_12; do
    "$TP" filter "$cap.tri/$seq/pose3d_world.npy" --capture "$cap" --cutoff 6 --order 4 --fill-gaps 10 \
      --out "$cap.tri/$seq/pose3d_world.filtered.npy" | sed "s/^/[filter] n$noise $seq: /"
  done
  "$PY" - "$cap" "$noise" <<'PY'
import json, os, sys
import numpy as np
cap, noise = sys.argv[1], sys.argv[2]
c = json.load(open(os.path.join(cap, "capture.json")))
for seq in c["sequences"]:
    name = seq["name"]
    gt = np.load(os.path.join(cap, c["ground_truth"]["poses3d_world"][name])).astype(np.float64)
    raw = np.load(os.path.join(cap + ".tri", name, "pose3d_world.npy")).astype(np.float64)
    fil = np.load(os.path.join(cap + ".tri", name, "pose3d_world.filtered.npy")).astype(np.float64)
    ok = np.isfinite(raw).all(-1) & np.isfinite(gt).all(-1)
    # One similarity gt ~ s R raw + t over every present joint of the raw triangulation (Umeyama).
    a, b = raw[ok], gt[ok]
    ma, mb = a.mean(0), b.mean(0)
    A, B = a - ma, b - mb
    U, S, Vt = np.linalg.svd(B.T @ A / len(a))
    D = np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = np.trace(np.diag(S) @ D) / (A ** 2).sum(-1).mean()
    align = lambda p: s * p @ R.T + (mb - s * R @ ma)
    err = lambda p, m: 1e3 * np.linalg.norm(align(p)[m] - gt[m], axis=-1)
    both = ok & np.isfinite(fil).all(-1)
    added = np.isfinite(fil).all(-1) & ~np.isfinite(raw).all(-1) & np.isfinite(gt).all(-1)
    e_raw, e_fil = err(raw, both), err(fil, both)
    line = ("[bench] %s px, %s: per-joint error on %d samples: triangulated mean %.1f / median %.1f mm, "
            "filtered mean %.1f / median %.1f mm (%.2fx)" %
            (noise, name, both.sum(), e_raw.mean(), np.median(e_raw), e_fil.mean(), np.median(e_fil), e_fil.mean() / e_raw.mean()))
    if added.any():
        # The filtered samples of the same joints within 10 frames of a filled one, for scale.
        near = np.zeros_like(added)
        for f, j in zip(*np.nonzero(added)):
            near[max(0, f - 10):f + 11, j] = True
        near &= both
        line += ("; %d samples filled, their error mean %.1f mm (the present filtered samples of those joints "
                 "within 10 frames: %.1f mm)" % (added.sum(), err(fil, added).mean(), err(fil, near).mean()))
    print(line)
PY
done
