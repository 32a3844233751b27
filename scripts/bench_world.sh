#!/usr/bin/env bash
# The gravity-aligned, floored world (calibrate --world, calib/world_frame.h),
# measured against independent references:
#  1. the Pose2Sim demo session (real OpenPose, 4 cameras): `tripose session`
#     with --world auto (the static trial's shanks) and --world motion, then
#     scripts/check_world.py (numpy, the files only): the vertical against
#     the board calibration's, the TRC reprojected through the exported TOML
#     as Pose2Sim reads them against the calibration's own reprojection, and
#     the ankles' lowest points against Pose2Sim's own TRC in the board world;
#  2. six CMU takes synthesised on a ring of 4 cameras (2 px noise, 30 fps),
#     self-calibrated with --world motion, against the true cameras
#     (scripts/world_vs_truth.py). Their floor errors are NOT independent:
#     the default ankle height (0.12 of the leg) is the median of these six
#     takes; their verticals are.
# About 2 minutes.
#   bash scripts/bench_world.sh [BUILD_DIR]
# Environment: OUT (default /tmp/tripose_bench_world), PYTHON (python3 with numpy).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
TP="$ROOT/${1:-build}/tripose"
[ -x "$TP" ] || { echo "bench_world: $TP not found; build first" >&2; exit 1; }
SHARED=${TRIPOSE_SHARED_DIR:-$ROOT/../shared}
OUT=${OUT:-/tmp/tripose_bench_world}
PY=${PYTHON:-}
if [ -z "$PY" ]; then
  for cand in python3 /usr/bin/python3; do
    if "$cand" -c "import numpy" 2>/dev/null; then PY=$cand; break; fi
  done
fi
[ -n "$PY" ] || { echo "bench_world: needs a python3 with numpy (set PYTHON)" >&2; exit 1; }
D="$SHARED/data/pose2sim/S00_Demo_Session"
CMU="$SHARED/data/cmu"
[ -d "$D" ] && [ -d "$CMU" ] || { echo "bench_world: $D or $CMU not found (shared data absent)" >&2; exit 1; }
rm -rf "$OUT"; mkdir -p "$OUT"
P=$D/S00_P00_SingleParticipant
echo "== Pose2Sim demo session (board calibration as the reference)"
for W in auto motion; do
  "$TP" session "$D" --out "$OUT/p2s_$W" --world $W --quiet >"$OUT/p2s_$W.log" 2>&1
  "$PY" scripts/check_world.py "$OUT/p2s_$W" "$D/S00_Calibration/Calib_qualisys.toml" \
    --ref-trc S00_P00_T00_StaticTrial=$P/S00_P00_T00_StaticTrial/pose-3d/S00_P00_T00_StaticTrial_0-12.trc \
    --ref-trc S00_P00_T01_BalancingTrial=$P/S00_P00_T01_BalancingTrial/pose-3d/S00_P00_T01_BalancingTrial_0-100.trc \
    >"$OUT/p2s_$W.json" || true
  "$PY" - "$OUT/p2s_$W.json" "$W" <<'PYEOF'
import json, sys
r = json.load(open(sys.argv[1]))
print(f"--world {sys.argv[2]}: vertical vs board median {r['vertical_deg']['median']:.2f} deg, max {r['vertical_deg']['max']:.2f}; "
      f"calibration reprojection {r['calibration_reprojection_median_px']:.2f} px")
for t, v in r["trials"].items():
    print(f"  {t}: TRC through TOML {v['reprojection_median_px']:.2f} px; lowest ankle {100*v['ankle_lowest_ours_m']:.1f} cm "
          f"(Pose2Sim's {100*min(v['reference_lowest_m']['RAnkle'], v['reference_lowest_m']['LAnkle']):.1f} cm, "
          f"heels {100*min(v['reference_lowest_m']['RHeel'], v['reference_lowest_m']['LHeel']):.1f}, "
          f"big toes {100*min(v['reference_lowest_m']['RBigToe'], v['reference_lowest_m']['LBigToe']):.1f}): "
          f"ankles vs Pose2Sim's {100*v['floor_error_m']:+.1f} cm"
          + (f"; feet's lowest points {100*v['feet_lowest_ours_m']:+.1f} cm" if 'feet_lowest_ours_m' in v else "")
          + f"; {v['markers']} markers, Pose2Sim's missing: {v.get('reference_markers_missing')}")
PYEOF
done
echo "== CMU takes, ring of 4, 2 px, --world motion, against the true cameras"
for m in bvh/131_01.bvh bvh/131_02.bvh bvh_retargeted/002_01.bvh bvh_retargeted/005_02.bvh asf_amc/01_01.amc asf_amc/09_12.amc; do
  n=$(basename "$m" | cut -d. -f1)
  "$TP" synth --motion "$CMU/$m" --rig ring:4 --noise-px 2 --fps 30 --out "$OUT/$n" >/dev/null 2>&1
  "$TP" calibrate "$OUT/$n" --out "$OUT/$n.cameras.json" --world motion --quiet 2>/dev/null
  echo "  $n $("$PY" scripts/world_vs_truth.py "$OUT/$n" "$OUT/$n.cameras.json")"
done
