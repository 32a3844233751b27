#!/usr/bin/env bash
# Acceptance benchmark of self-calibration and triangulation (issue 3).
#
#   scripts/bench_calibration.sh [BUILD_DIR]        (default: build)
#
# 1. Synthetic captures from the CMU takes in ../shared/data/cmu with
#    `tripose synth --rig h36m:S1 --fps 50`, at noise 0 and at 5 px + 2%
#    outliers. For each: calibrate + triangulate with --method default and
#    --method paper, and the oracle (triangulate with the TRUE cameras, a
#    cameras file built from the capture's ground truth; only this script and
#    its table helper read the ground truth).
# 2. Real data, when ../shared/data/pose2sim is there: the Pose2Sim balancing
#    trial imported with its board calibration (CAPTURE/reference_cameras.json);
#    our rig against the board's.
# 3. Speed: calibrate + triangulate (one `triangulate` without --cameras) of
#    a 10,000-frame x 4-view capture, with all threads and with one.
# 3b. Triangulation with the true cameras against an independent numpy DLT
#    (scripts/oracle_dlt.py) at four noise levels, 4 and 3 cameras.
# 4. Speed of the per-frame paper method against OpenCV's per-frame path and
#    of the DLT fast path, one core, in one Google Benchmark run
#    (BUILD_DIR/src/tripose/calib/bench_calib_paper, built with
#    -DTRIPOSE_BUILD_BENCHMARKS=ON; skipped when it is absent).
# Prints a table (scripts/calibration_table.py); JSON in $OUT/table.json.
# Environment: OUT (work folder, default /tmp/tripose_bench_calibration),
#   THREADS (default: nproc), PYTHON (a python3 with numpy).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD=${1:-build}
TP="$ROOT/$BUILD/tripose"
[ -x "$TP" ] || { echo "bench_calibration: $TP not found; build first" >&2; exit 1; }
SHARED=${TRIPOSE_SHARED_DIR:-$ROOT/../shared}
CMU="$SHARED/data/cmu"
P2S="$SHARED/data/pose2sim/S00_Demo_Session"
OUT=${OUT:-/tmp/tripose_bench_calibration}
THREADS=${THREADS:-$(nproc)}
PY=${PYTHON:-}
if [ -z "$PY" ]; then
  for cand in python3 /usr/bin/python3; do
    if "$cand" -c "import numpy" 2>/dev/null; then PY=$cand; break; fi
  done
fi
[ -n "$PY" ] || { echo "bench_calibration: needs a python3 with numpy (set PYTHON)" >&2; exit 1; }
TABLE="$ROOT/scripts/calibration_table.py"
[ -d "$CMU" ] || { echo "bench_calibration: $CMU not found (shared data absent)" >&2; exit 1; }
mkdir -p "$OUT"
ROWS="$OUT/rows.tsv"
: >"$ROWS"

now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.3f", b - a }'; }

# The CMU takes, one sequence each.
MOTIONS=(
  --motion "$CMU/asf_amc/01_01.amc"
  --motion "$CMU/asf_amc/09_12.amc"
  --motion "$CMU/bvh/131_01.bvh"
  --motion "$CMU/bvh/131_03.bvh"
  --motion "$CMU/bvh_retargeted/002_01.bvh"
  --motion "$CMU/bvh_retargeted/005_02.bvh"
)

run_methods() {  # CONDITION CAPTURE
  local cond=$1 cap=$2 dir="$OUT/$1"
  mkdir -p "$dir"
  "$PY" "$TABLE" gt-cameras "$cap" "$dir/gt_cameras.json"
  for method in default paper; do
    echo "[bench] $cond: calibrate + triangulate, method $method" >&2
    local t0 t1 tc tt
    t0=$(now)
    "$TP" calibrate "$cap" --out "$dir/cameras_$method.json" --method "$method" --threads "$THREADS" --quiet
    tc=$(elapsed "$t0")
    t1=$(now)
    "$TP" triangulate "$cap" --cameras "$dir/cameras_$method.json" --out "$dir/tri_$method" --method "$method" \
      --threads "$THREADS" --quiet
    tt=$(elapsed "$t1")
    printf 'synth\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$cond" "$method" "$cap" "$dir/cameras_$method.json" \
      "$dir/tri_$method" "$tc" "$tt" >>"$ROWS"
  done
  echo "[bench] $cond: oracle (true cameras)" >&2
  local t0 tt
  t0=$(now)
  "$TP" triangulate "$cap" --cameras "$dir/gt_cameras.json" --out "$dir/tri_oracle" --threads "$THREADS" --quiet
  tt=$(elapsed "$t0")
  printf 'synth\t%s\toracle\t%s\t%s\t%s\t0\t%s\n' "$cond" "$cap" "$dir/gt_cameras.json" "$dir/tri_oracle" "$tt" \
    >>"$ROWS"
}

# 1. Synthetic.
echo "[bench] synthesising captures" >&2
"$TP" synth "${MOTIONS[@]}" --rig h36m:S1 --noise-px 0 --outliers 0 --fps 50 --seed 1 --out "$OUT/cap_exact" >/dev/null
"$TP" synth "${MOTIONS[@]}" --rig h36m:S1 --noise-px 5 --outliers 0.02 --fps 50 --seed 1 --out "$OUT/cap_noisy" \
  >/dev/null
run_methods "exact" "$OUT/cap_exact"
run_methods "5px+2%" "$OUT/cap_noisy"

# 2. Real data.
if [ -d "$P2S" ]; then
  echo "[bench] real data: Pose2Sim balancing trial" >&2
  TRIAL="$P2S/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial/pose-associated"
  REAL="$OUT/cap_real"
  rm -rf "$REAL"
  "$TP" import openpose --calib "$P2S/S00_Calibration/Calib_qualisys.toml" --out "$REAL" \
    "$TRIAL/cam01_json" "$TRIAL/cam02_json" "$TRIAL/cam03_json" "$TRIAL/cam04_json" >/dev/null
  REF="$REAL/reference_cameras.json"
  "$TP" triangulate "$REAL" --cameras "$REF" --out "$OUT/real/tri_board" --threads "$THREADS" --quiet
  # The same detections for both rigs: no view is rejected (the default
  # rejection depends on the rig, so its medians are over different sets).
  "$TP" triangulate "$REAL" --cameras "$REF" --out "$OUT/real/tri_board_all" --view-outlier-px 100000 \
    --threads "$THREADS" --quiet
  for method in default paper; do
    t0=$(now)
    if "$TP" calibrate "$REAL" --out "$OUT/real/cameras_$method.json" --method "$method" --threads "$THREADS" \
      --quiet 2>"$OUT/real/calibrate_$method.err"; then
      tc=$(elapsed "$t0")
      "$TP" triangulate "$REAL" --cameras "$OUT/real/cameras_$method.json" --out "$OUT/real/tri_$method" \
        --method "$method" --threads "$THREADS" --quiet
      "$TP" triangulate "$REAL" --cameras "$OUT/real/cameras_$method.json" --out "$OUT/real/tri_${method}_all" \
        --view-outlier-px 100000 --threads "$THREADS" --quiet
      printf 'real\tpose2sim\t%s\t%s\t%s\t%s\t%s\t0\t%s\t%s\t%s\t%s\n' "$method" "$REAL" \
        "$OUT/real/cameras_$method.json" "$OUT/real/tri_$method" "$tc" "$REF" "$OUT/real/tri_board" \
        "$OUT/real/tri_${method}_all" "$OUT/real/tri_board_all" >>"$ROWS"
    else
      echo "[bench] real data, method $method: calibration failed: $(tail -1 "$OUT/real/calibrate_$method.err")" >&2
    fi
  done
fi

# 3. Speed: 10,000 frames x 4 views (200 s of the built-in mixed motion at 50 fps, 5 px + 2%).
echo "[bench] speed: 10,000 frames x 4 views" >&2
SPEED="$OUT/cap_speed"
"$TP" synth --builtin mixed --builtin-seconds 200 --rig h36m:S1 --noise-px 5 --outliers 0.02 --fps 50 \
  --seed 2 --out "$SPEED" >/dev/null
FRAMES=$("$PY" -c "import json,sys; c=json.load(open(sys.argv[1]+'/capture.json')); print(sum(s['frames'] for s in c['sequences']))" "$SPEED")
t0=$(now)
"$TP" triangulate "$SPEED" --out "$OUT/speed_tri" --threads "$THREADS" --quiet
ts=$(elapsed "$t0")
t0=$(now)
"$TP" triangulate "$SPEED" --out "$OUT/speed_tri1" --threads 1 --quiet
ts1=$(elapsed "$t0")

"$PY" "$TABLE" table "$ROWS" --json "$OUT/table.json"
printf '\nSpeed: calibrate + triangulate (default method, one command) of %s frames x 4 views: %.2f s with %s threads, %.2f s with 1 thread\n' \
  "$FRAMES" "$ts" "$THREADS" "$ts1"

# 3b. Triangulation with the TRUE cameras against an independent oracle: a
# confidence-weighted all-view DLT in numpy (scripts/oracle_dlt.py, no code
# shared with the project's triangulator), at 0 px, 2 px, 5 px + 2% and
# 10 px + 5% outliers, with 4 cameras (H36M S1) and 3 (a ring); tripose with
# the automatic view-outlier threshold (the default) and the old fixed 15 px.
echo "[bench] triangulation vs the independent DLT oracle" >&2
ORACLE="$ROOT/scripts/oracle_dlt.py"
echo ""
echo "Triangulation with the true cameras vs a confidence-weighted all-view DLT (numpy, independent), P-MPJPE on frames both complete:"
echo "| rig | noise | view outlier | P-MPJPE (mm) | oracle DLT (mm) | ratio | coverage | oracle coverage |"
echo "|---|---|---|---|---|---|---|---|"
for rig in h36m:S1 ring:3; do
  for cond in "0 0" "2 0" "5 0.02" "10 0.05"; do
    set -- $cond
    tag="tri_${rig//:/_}_${1}px_${2}"
    cap="$OUT/$tag"
    "$TP" synth "${MOTIONS[@]}" --rig "$rig" --noise-px "$1" --outliers "$2" --fps 50 --seed 3 --out "$cap" >/dev/null
    "$PY" "$TABLE" gt-cameras "$cap" "$cap.gt_cameras.json"
    for vo in auto 15; do
      "$TP" triangulate "$cap" --cameras "$cap.gt_cameras.json" --out "$cap.tri_$vo" --view-outlier-px "$vo" \
        --threads "$THREADS" --quiet
      "$PY" "$ORACLE" "$cap" "$cap.tri_$vo" --json "$cap.tri_$vo.oracle.json" >/dev/null
      "$PY" -c "import json,sys; r=json.load(open(sys.argv[1])); print('| %s | %s px + %g%% | %s | %.2f | %.2f | %.3fx | %.2f%% | %.2f%% |' % (sys.argv[2], sys.argv[3], 100*float(sys.argv[4]), sys.argv[5], r['p_mpjpe_mm'], r['oracle_p_mpjpe_mm'], r['ratio'], 100*r['coverage'], 100*r['oracle_coverage']))" \
        "$cap.tri_$vo.oracle.json" "$rig" "$1" "$2" "$vo"
    done
  done
done

# 3c. Unknown lenses and unsynchronised cameras (issue 13 targets). Lenses:
# a 4-camera ring with true focals 1000, 1333, 1667 and 2000 px, every
# capture focal made a guess 50% off (x1.5, x0.5, x1.5, x0.5). Time offsets:
# the H36M S1 rig with cameras late by whole frames up to 60 and by
# fractions; P-MPJPE against the same motion synchronised (same noise seed).
# Each with `calibrate` (defaults: focal estimation, --sync auto) and
# `triangulate --cameras` of its result.
echo "[bench] unknown lenses and time offsets" >&2
echo ""
echo "Unknown lenses (ring of 4, true focals 1000-2000 px, guesses 50% off) and time offsets (H36M S1), CMU takes:"
echo "| case | noise | rot median (deg) | rot max (deg) | focal err max | offsets err max (frames) | offsets exact | P-MPJPE (mm) | synchronised / true-lens P-MPJPE (mm) | calibrate (s) |"
echo "|---|---|---|---|---|---|---|---|---|---|"
rig_case() {  # TAG NOISE OUTLIERS CAP REF_TRI OFFSETS
  local tag=$1 cap=$4 t0 tc args=()
  t0=$(now)
  "$TP" calibrate "$cap" --out "$cap.cameras.json" --threads "$THREADS" --quiet 2>"$cap.calibrate.err"
  tc=$(elapsed "$t0")
  "$TP" triangulate "$cap" --cameras "$cap.cameras.json" --out "$cap.tri" --threads "$THREADS" --quiet
  [ -n "$5" ] && args+=(--ref "$5")
  [ -n "$6" ] && args+=(--offsets "$6")
  "$PY" "$TABLE" rig-row "$cap" "$cap.cameras.json" "$cap.tri" "${args[@]}" >"$cap.row.json"
  "$PY" -c "import json,sys; r=json.load(open(sys.argv[1])); g=lambda k,f: (f % r[k]) if k in r else '-'; print('| %s | %s px + %g%% | %.4f | %.4f | %.2f%% | %s | %s | %.2f | %s | %s |' % (sys.argv[2], sys.argv[3], 100*float(sys.argv[4]), r['rot_median_deg'], r['rot_max_deg'], r['focal_err_max_pct'], g('offset_err_max_frames', '%.3f'), g('offset_exact_share', '%.2f'), r['p_mpjpe_mm'], g('ref_p_mpjpe_mm', '%.2f'), sys.argv[5]))" \
    "$cap.row.json" "$tag" "$2" "$3" "$tc"
}
for cond in "2 0" "5 0.02"; do
  set -- $cond
  base="$OUT/lens_true_${1}px"
  "$TP" synth "${MOTIONS[@]}" --rig ring:4 --focals 1000,1333,1667,2000 --noise-px "$1" --outliers "$2" --fps 50 \
    --seed 4 --out "$base" >/dev/null
  "$PY" "$TABLE" gt-cameras "$base" "$base.gt_cameras.json"
  "$TP" triangulate "$base" --cameras "$base.gt_cameras.json" --out "$base.tri_true" --threads "$THREADS" --quiet
  cap="$OUT/lens_guess_${1}px"
  rm -rf "$cap" && cp -r "$base" "$cap"
  "$PY" "$TABLE" guess-focal "$cap" 1.5,0.5,1.5,0.5
  rig_case "focal unknown" "$1" "$2" "$cap" "$base.tri_true" ""
done
SYNC_REF="$OUT/sync_ref_2px"
"$TP" synth "${MOTIONS[@]}" --rig h36m:S1 --noise-px 2 --fps 50 --seed 5 --out "$SYNC_REF" >/dev/null
"$TP" calibrate "$SYNC_REF" --out "$SYNC_REF.cameras.json" --sync none --threads "$THREADS" --quiet 2>/dev/null
"$TP" triangulate "$SYNC_REF" --cameras "$SYNC_REF.cameras.json" --out "$SYNC_REF.tri" --threads "$THREADS" --quiet
for offs in "0,23,-41,60" "0,-60,37,12" "0,7.3,-12.6,30.45"; do
  cap="$OUT/sync_${offs//[,.]/_}"
  "$TP" synth "${MOTIONS[@]}" --rig h36m:S1 --noise-px 2 --fps 50 --seed 5 --time-offsets "$offs" --out "$cap" \
    >/dev/null
  rig_case "offsets $offs" 2 0 "$cap" "$SYNC_REF.tri" "$offs"
done

# 4. Per-frame paper method vs OpenCV's per-frame path, and DLT, one core.
# OPENBLAS_NUM_THREADS=1: nothing here calls BLAS, but an idle OpenBLAS
# worker spins on the second core after start-up and slows the measurement.
BENCH="$ROOT/$BUILD/src/tripose/calib/bench_calib_paper"
if [ -x "$BENCH" ]; then
  echo "" 
  echo "Per-frame speed, one core (items_per_second = multi-view frames/s; median of 3):"
  OPENBLAS_NUM_THREADS=1 "$BENCH" --benchmark_filter='PaperMethod|TriangulateDLT' --benchmark_repetitions=3 \
    --benchmark_report_aggregates_only=true --benchmark_counters_tabular=true 2>/dev/null | grep -E 'Benchmark|_median'
else
  echo "(per-frame speed skipped: $BENCH not built; configure with -DTRIPOSE_BUILD_BENCHMARKS=ON)"
fi
