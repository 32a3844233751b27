#!/usr/bin/env bash
# Speed of the paper's per-frame method, against OpenCV in the same run.
#
#   scripts/bench_paper_speed.sh [BUILD_DIR]        (default: build)
#
# 1. One core, per frame (BUILD_DIR/src/tripose/calib/bench_calib_paper, built
#    with -DTRIPOSE_BUILD_BENCHMARKS=ON; skipped when absent): tripose's
#    PaperFrameSolver against OpenCV's findFundamentalMat + recoverPose +
#    correctMatches + triangulatePoints (C++), 4 cameras, 6 pairs, at 0, 2
#    and 5 px; medians of 3 repetitions, with OPENBLAS_NUM_THREADS=1. Also
#    tripose with RANSAC's minimal samples solved one by one (the path before
#    the 4-lane batch; the same samples and results) in the same process.
# 2. End to end on one capture (built-in mixed motion, FRAMES frames at 50
#    fps on the H36M S1 rig, 5 px noise, view filter off, no sync search):
#    `tripose calibrate --method paper` then `tripose triangulate --method
#    paper --cameras` (which reuses the per-frame solutions calibrate wrote
#    beside the cameras), with 1 and with 2 threads; and the Python/OpenCV
#    peer (scripts/peer_paper_opencv.py: the same method with cv2, per frame
#    and pair) on the same capture. CPU seconds (user + sys) and wall
#    seconds, the ratios, the load before each run, and the mean rotation
#    error of the pairs against the capture's ground truth for both.
# Environment: OUT (work folder, default /tmp/tripose_bench_paper), FRAMES
#   (default 5000), PYTHON (a python3 with numpy and cv2).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD=${1:-build}
TP="$ROOT/$BUILD/tripose"
[ -x "$TP" ] || { echo "bench_paper_speed: $TP not found; build first" >&2; exit 1; }
OUT=${OUT:-/tmp/tripose_bench_paper}
FRAMES=${FRAMES:-5000}
PY=${PYTHON:-}
if [ -z "$PY" ]; then
  for cand in python3 /usr/bin/python3; do
    if "$cand" -c "import numpy, cv2" 2>/dev/null; then PY=$cand; break; fi
  done
fi
[ -n "$PY" ] || { echo "bench_paper_speed: needs a python3 with numpy and cv2 (set PYTHON)" >&2; exit 1; }
mkdir -p "$OUT"
load() { cut -d' ' -f1 /proc/loadavg; }

BENCH="$ROOT/$BUILD/src/tripose/calib/bench_calib_paper"
if [ -x "$BENCH" ]; then
  echo "== 1. per frame, one core (bench_calib_paper; load $(load))"
  OPENBLAS_NUM_THREADS=1 "$BENCH" --benchmark_filter='BM_PaperMethod(Tripose|TriposeOneByOne|OpenCV)/' --benchmark_repetitions=3 \
    --benchmark_report_aggregates_only=true --benchmark_format=json >"$OUT/bench.json" 2>/dev/null
  "$PY" - "$OUT/bench.json" <<'EOF'
import json, sys
rows = {}
for b in json.load(open(sys.argv[1]))["benchmarks"]:
    if b.get("aggregate_name") != "median":
        continue
    name, arg = b["run_name"].split("/")
    rows[(name.replace("BM_PaperMethod", ""), int(arg.split(":")[1]) / 10)] = b
print("| noise px | tripose frames/s | one by one frames/s | batch gain | OpenCV frames/s | ratio | tripose RANSAC iterations per pair | rotation error tripose / OpenCV (deg) | valid pairs tripose / OpenCV |")
print("|---|---|---|---|---|---|---|---|---|")
for noise in sorted({k[1] for k in rows}):
    t, o, s = rows.get(("Tripose", noise)), rows.get(("OpenCV", noise)), rows.get(("TriposeOneByOne", noise))
    if not t or not o:
        continue
    one = f"{s['items_per_second']:.0f} | {t['items_per_second'] / s['items_per_second']:.2f}x" if s else "- | -"
    print(f"| {noise:g} | {t['items_per_second']:.0f} | {one} | {o['items_per_second']:.1f} | {t['items_per_second'] / o['items_per_second']:.1f}x "
          f"| {t.get('iters_per_pair', float('nan')):.0f} | {t['rot_err_deg']:.3g} / {o['rot_err_deg']:.3g} "
          f"| {t['valid_pairs']:.2f} / {o['valid_pairs']:.2f} |")
EOF
else
  echo "== 1. skipped: $BENCH not built (-DTRIPOSE_BUILD_BENCHMARKS=ON)"
fi

echo
echo "== 2. end to end, $FRAMES frames x 4 views, 5 px"
SECONDS_LEN=$(awk -v f="$FRAMES" 'BEGIN { printf "%.2f", f / 50 }')
CAP="$OUT/cap"
rm -rf "$CAP"
"$TP" synth --builtin mixed --builtin-seconds "$SECONDS_LEN" --rig h36m:S1 --noise-px 5 --fps 50 --seed 3 \
  --out "$CAP" >/dev/null
COMMON=(--method paper --no-view-filter --sync none --quiet)
TIMEFORMAT='%R %U %S'
run_timed() {  # label, command...: appends "label wall cpu load" to rows
  local label=$1 l
  shift
  l=$(load)
  local t
  t=$({ time "$@" >/dev/null 2>"$OUT/$label.stderr"; } 2>&1 | tail -1)
  awk -v lab="$label" -v l="$l" -v t="$t" 'BEGIN { split(t, a, " "); printf "%s %.3f %.3f %s\n", lab, a[1], a[2] + a[3], l }' \
    >>"$OUT/rows.txt"
}
: >"$OUT/rows.txt"
for th in 1 2; do
  rm -f "$OUT/cam$th.json" "$OUT/cam$th.paper-frames.bin"
  run_timed "calibrate_t$th" "$TP" calibrate "$CAP" "${COMMON[@]}" --threads "$th" --out "$OUT/cam$th.json"
  run_timed "triangulate_t$th" "$TP" triangulate "$CAP" "${COMMON[@]}" --threads "$th" --cameras "$OUT/cam$th.json" \
    --out "$OUT/tri$th"
done
L=$(load)
"$PY" "$ROOT/scripts/peer_paper_opencv.py" "$CAP" --json "$OUT/peer.json" >/dev/null
"$PY" - "$OUT" "$L" "$CAP" <<'EOF'
import json, math, sys
import numpy as np
out, peer_load, cap = sys.argv[1], sys.argv[2], sys.argv[3]
rows = {}
for line in open(f"{out}/rows.txt"):
    lab, wall, cpu, load = line.split()
    rows[lab] = (float(wall), float(cpu), load)
peer = json.load(open(f"{out}/peer.json"))
frames = peer["frames"]
gt = json.load(open(f"{cap}/capture.json"))["ground_truth"]["cameras"]
def rig_error(path):
    cams = json.load(open(path))["cameras"]
    R = [np.array(c["R"] if "R" in c else c["cam_from_world_R"]) for c in cams]
    Rt = [np.array(gt[c["name"]]["R"]) for c in cams]
    errs = []
    for a in range(len(R)):
        for b in range(a + 1, len(R)):
            M = (R[b] @ R[a].T).T @ (Rt[b] @ Rt[a].T)
            errs.append(math.degrees(math.acos(max(-1, min(1, (np.trace(M) - 1) / 2)))))
    return sum(errs) / len(errs)
print(f"| run | wall s | CPU s | frames/s (wall) | load before |")
print("|---|---|---|---|---|")
for lab in ["calibrate_t1", "triangulate_t1", "calibrate_t2", "triangulate_t2"]:
    w, c, l = rows[lab]
    print(f"| tripose {lab.replace('_t', ', threads ')} | {w:.2f} | {c:.2f} | {frames / w:.0f} | {l} |")
print(f"| Python/OpenCV peer (calibration + triangulation) | {peer['wall_s']:.2f} | {peer['cpu_s']:.2f} | {frames / peer['wall_s']:.1f} | {peer_load} |")
for th in (1, 2):
    w = rows[f"calibrate_t{th}"][0] + rows[f"triangulate_t{th}"][0]
    c = rows[f"calibrate_t{th}"][1] + rows[f"triangulate_t{th}"][1]
    print(f"end to end, {th} thread(s): tripose {w:.2f} s wall / {c:.2f} s CPU; peer {peer['wall_s']:.2f} s; "
          f"ratio {peer['wall_s'] / w:.1f}x wall, {peer['cpu_s'] / c:.1f}x CPU")
print(f"mean pair rotation error vs truth: tripose {rig_error(out + '/cam1.json'):.2f} deg, "
      f"peer {peer.get('mean_pair_rotation_error_deg', float('nan')):.2f} deg")
EOF
