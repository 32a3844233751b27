#!/usr/bin/env bash
# Scores a lifter on the real Pose2Sim demo recording: each of the 4 cameras
# of the balancing and the static trial lifted alone from its OpenPose
# detections (`tripose infer --input pose/camNN_json --calib ...`), P-MPJPE
# against Pose2Sim's own triangulation (TRC), by scripts/lifter_pose2sim.py
# (joint mapping in its docstring).
#
#   bash scripts/lifter_pose2sim.sh [MODEL] [BUILD_DIR]
# MODEL: a packed model or MODEL_DIR (default: the shipped default lifter).
# OUT (default /tmp/tripose_lifter_pose2sim) gets the predictions and one
# JSON per trial.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
MODEL=${1:-}
BUILD=${2:-build}
TP=${TRIPOSE_BIN:-$ROOT/$BUILD/tripose}
[ -x "$TP" ] || { echo "lifter_pose2sim: $TP not found; build first (bash scripts/setup.sh)" >&2; exit 1; }
SHARED=${TRIPOSE_SHARED_DIR:-$ROOT/../shared}
DEMO="$SHARED/data/pose2sim/S00_Demo_Session"
[ -d "$DEMO" ] || { echo "lifter_pose2sim: $DEMO not found (the shared Pose2Sim demo is needed)" >&2; exit 1; }
OUT=${OUT:-/tmp/tripose_lifter_pose2sim}
rm -rf "$OUT"
mkdir -p "$OUT"
model=()
[ -n "$MODEL" ] && model=(--model "$MODEL")
for trial in S00_P00_T01_BalancingTrial S00_P00_T00_StaticTrial; do
  dir="$DEMO/S00_P00_SingleParticipant/$trial"
  preds=()
  for c in 1 2 3 4; do
    "$TP" infer "${model[@]}" --input "$dir/pose/cam0${c}_json" --calib "$DEMO/S00_Calibration/Calib_qualisys.toml" \
      --camera "cam_0$c" --out "$OUT/$trial/cam0$c" --quiet 2>"$OUT/$trial.cam0$c.log" ||
      { cat "$OUT/$trial.cam0$c.log" >&2; exit 1; }
    preds+=("$OUT/$trial/cam0$c/$trial.npy")
  done
  trc=$(ls "$dir"/pose-3d/*.trc | grep -v filt | head -1)
  echo "== $trial (TRC $(basename "$trc"))"
  /usr/bin/python3 scripts/lifter_pose2sim.py "$trc" "${preds[@]}" --json "$OUT/$trial.json"
done
