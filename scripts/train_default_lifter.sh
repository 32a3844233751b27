#!/usr/bin/env bash
# Trains the default lifter that `tripose infer` uses without --model, and
# packs it (weights and options only) into models/lifter/default.pt.
#
# Data: the CMU takes of ../shared/data/cmu (free for research and commercial
# use; the Bandai Namco takes are CC BY-NC and never train a shipped model)
# plus the built-in procedural motions, put on the Human3.6M S1 rig with
# detector-like noise. Weak supervision only: the capture is self-calibrated
# and triangulated from its 2D, and the lifter learns from that (mode mv);
# validation (best.pt) is against the triangulation of a held-out take, never
# against 3D labels.
#
#   bash scripts/train_default_lifter.sh [BUILD_DIR]
#   OUT=/tmp/x EPOCHS=6 STEPS=600 bash scripts/train_default_lifter.sh
# Every phase is skipped when its output exists, so a killed run continues
# (the training with --resume).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD=${1:-build}
TP=${TRIPOSE_BIN:-$ROOT/$BUILD/tripose}
[ -x "$TP" ] || { echo "train_default_lifter: $TP not found; build first (bash scripts/setup.sh)" >&2; exit 1; }
SHARED=${TRIPOSE_SHARED_DIR:-$ROOT/../shared}
CMU="$SHARED/data/cmu"
[ -d "$CMU" ] || { echo "train_default_lifter: $CMU not found (the shared CMU takes are needed)" >&2; exit 1; }
OUT=${OUT:-/tmp/tripose_default_lifter}
HIDDEN=${HIDDEN:-256}
EPOCHS=${EPOCHS:-6}
STEPS=${STEPS:-600}
BATCH=${BATCH:-64}
THREADS=${THREADS:-$(nproc)}
SEED=${SEED:-1}
DEST=${DEST:-$ROOT/models/lifter/default.pt}
mkdir -p "$OUT"
start=$(date +%s)

CAP="$OUT/capture"
if [ ! -f "$CAP/capture.json" ]; then
  echo "[default lifter] synth: 11 CMU takes and the built-in motions on h36m:S1, 4 px noise, outliers, dropouts" >&2
  "$TP" synth --rig h36m:S1 --fps 50 --noise-px 4 --outliers 0.02 --dropouts 0.03 --seed "$SEED" --out "$CAP" \
    --motion "$CMU/asf_amc/01_01.amc" --motion "$CMU/asf_amc/09_12.amc" \
    --motion "$CMU/bvh/131_01.bvh" --motion "$CMU/bvh/131_02.bvh" --motion "$CMU/bvh/131_03.bvh" \
    --motion "$CMU/bvh_retargeted/001_08.bvh" --motion "$CMU/bvh_retargeted/002_01.bvh" \
    --motion "$CMU/bvh_retargeted/002_03.bvh" --motion "$CMU/bvh_retargeted/002_04.bvh" \
    --motion "$CMU/bvh_retargeted/005_02.bvh" \
    --builtin walk,jog,jump,turn,squat,wave --builtin-seconds 20 >"$OUT/synth.log"
fi
if [ ! -f "$OUT/triangulation/triangulation.json" ]; then
  echo "[default lifter] calibrate + triangulate (keypoints only)" >&2
  "$TP" calibrate "$CAP" --out "$OUT/cameras.json" --threads "$THREADS" --quiet
  "$TP" triangulate "$CAP" --cameras "$OUT/cameras.json" --out "$OUT/triangulation" --threads "$THREADS" --quiet
fi
SEQS=$(/usr/bin/python3 -c "import json,sys; print(','.join(s['name'] for s in json.load(open(sys.argv[1]))['sequences']))" "$CAP/capture.json")
VAL=002_04
TRAIN=$(echo "$SEQS" | tr ',' '\n' | grep -vx "$VAL" | paste -sd, -)
if [ ! -f "$OUT/model/done" ]; then
  resume=()
  [ -f "$OUT/model/last.pt" ] && resume=(--resume)
  echo "[default lifter] train: mv, GRUA 27 frames, hidden $HIDDEN, $EPOCHS x $STEPS steps of $BATCH" >&2
  "$TP" train --capture "$CAP" --triangulation "$OUT/triangulation" --cameras "$OUT/cameras.json" \
    --train-seqs "$TRAIN" --val-seqs "$VAL" --mode mv --model gru --window 27 --hidden "$HIDDEN" \
    --epochs "$EPOCHS" --max-steps "$STEPS" --batch "$BATCH" --lr-decay 0.85 --seed "$SEED" --threads "$THREADS" \
    --progress lines --out "$OUT/model" "${resume[@]}" 2>&1 | grep -E "^train:|100%" >&2
  touch "$OUT/model/done"
fi
mkdir -p "$(dirname "$DEST")"
"$TP" pack-model "$OUT/model" --out "$DEST" \
  --note "scripts/train_default_lifter.sh: CMU takes (${TRAIN}) and built-in motions on h36m:S1, weak (mv); validated on ${VAL} against its triangulation"
ls -l "$DEST" >&2
echo "[default lifter] total $(($(date +%s) - start)) s (HIDDEN=$HIDDEN EPOCHS=$EPOCHS STEPS=$STEPS BATCH=$BATCH THREADS=$THREADS)" >&2
