#!/usr/bin/env bash
# Trains the default lifter that `tripose infer` uses without --model, and
# packs it (weights and options only) into models/lifter/default.pt.
#
# Data: the CMU takes of ../shared/data/cmu (free for research and commercial
# use; the Bandai Namco takes are CC BY-NC and never train a shipped model)
# plus the built-in procedural motions, put on the Human3.6M S1 rig and on
# RIGS rigs drawn at random (`synth --rig random:N`, 2-8 cameras, heights,
# distances, pitch, roll up to 30 deg, image sizes and focal lengths of their
# own), each rig with its own detector-like noise (2-6 px, outliers with
# left/right swaps, occlusion dropouts) and playback speed (0.8-1.25x).
# Weak supervision only: every rig is self-calibrated and triangulated from
# its 2D alone, the parts are merged (`tripose merge`), and the lifter learns
# from that (mode mv); validation (best.pt) is against the triangulation of a
# held-out take, never against 3D labels.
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
STEPS=${STEPS:-1000}
RIGS=${RIGS:-8}
BATCH=${BATCH:-64}
THREADS=${THREADS:-$(nproc)}
SEED=${SEED:-1}
DEST=${DEST:-$ROOT/models/lifter/default.pt}
mkdir -p "$OUT"
start=$(date +%s)

MOTIONS=(--motion "$CMU/asf_amc/01_01.amc" --motion "$CMU/asf_amc/09_12.amc"
  --motion "$CMU/bvh/131_01.bvh" --motion "$CMU/bvh/131_02.bvh" --motion "$CMU/bvh/131_03.bvh"
  --motion "$CMU/bvh_retargeted/001_08.bvh" --motion "$CMU/bvh_retargeted/002_01.bvh"
  --motion "$CMU/bvh_retargeted/002_03.bvh" --motion "$CMU/bvh_retargeted/002_04.bvh"
  --motion "$CMU/bvh_retargeted/005_02.bvh"
  --builtin walk,jog,jump,turn,squat,wave,freestyle --builtin-seconds 20)
# Part k: its rig, cameras, noise (px) and playback speed. Part s1 is the
# Human3.6M S1 rig (the data of earlier versions of this model).
CAMS=(3 5 2 8 4 6 7 4 3 5 2 6)
NOISE=(3 5 2 6 4 4 5 3 6 2 4 5)
SPEED=(1.0 0.8 1.25 1.0 0.8 1.25 1.0 1.25 0.8 1.0 1.25 0.8)
[ "$RIGS" -le "${#CAMS[@]}" ] || { echo "train_default_lifter: RIGS must be at most ${#CAMS[@]}" >&2; exit 1; }
names=(s1)
for ((k = 1; k <= RIGS; k++)); do names+=("r$k"); done
merge=()
for name in "${names[@]}"; do
  part="$OUT/parts/$name"
  if [ "$name" = s1 ]; then
    rig=(--rig h36m:S1 --noise-px 4 --speed 1.0 --seed "$SEED")
  else
    k=${name#r}
    rig=(--rig "random:${CAMS[k - 1]}" --rig-seed $((SEED * 100 + k)) --noise-px "${NOISE[k - 1]}"
      --speed "${SPEED[k - 1]}" --seed $((SEED * 100 + k)))
  fi
  if [ ! -f "$part/capture/capture.json" ]; then
    echo "[default lifter] synth $name: ${rig[*]}" >&2
    mkdir -p "$part"
    "$TP" synth "${rig[@]}" --fps 50 --outliers 0.02 --dropouts 0.03 --out "$part/capture" "${MOTIONS[@]}" \
      >"$part/synth.log"
  fi
  if [ ! -f "$part/triangulation/triangulation.json" ]; then
    echo "[default lifter] calibrate + triangulate $name (keypoints only)" >&2
    "$TP" calibrate "$part/capture" --out "$part/cameras.json" --threads "$THREADS" --quiet
    "$TP" triangulate "$part/capture" --cameras "$part/cameras.json" --out "$part/triangulation" \
      --threads "$THREADS" --quiet
  fi
  merge+=(--capture "$part/capture" --triangulation "$part/triangulation" --cameras "$part/cameras.json")
done
CAP="$OUT/merged"
if [ ! -f "$CAP/capture.json" ]; then
  "$TP" merge "${merge[@]}" --names "$(IFS=,; echo "${names[*]}")" --out "$CAP" >&2
fi
SEQS=$(/usr/bin/python3 -c "import json,sys; print(','.join(s['name'] for s in json.load(open(sys.argv[1]))['sequences']))" "$CAP/capture.json")
VAL=$(echo "$SEQS" | tr ',' '\n' | grep -E '_002_04$' | paste -sd, -)
TRAIN=$(echo "$SEQS" | tr ',' '\n' | grep -vE '_002_04$' | paste -sd, -)
if [ ! -f "$OUT/model/done" ]; then
  resume=()
  [ -f "$OUT/model/last.pt" ] && resume=(--resume)
  echo "[default lifter] train: mv, GRUA 27 frames, hidden $HIDDEN, $EPOCHS x $STEPS steps of $BATCH, ${#names[@]} rigs" >&2
  "$TP" train --capture "$CAP" --triangulation "$CAP/triangulation" \
    --train-seqs "$TRAIN" --val-seqs "$VAL" --mode mv --model gru --window 27 --hidden "$HIDDEN" \
    --epochs "$EPOCHS" --max-steps "$STEPS" --batch "$BATCH" --lr-decay 0.85 --seed "$SEED" --threads "$THREADS" \
    --progress lines --out "$OUT/model" "${resume[@]}" >"$OUT/train.log" 2>&1 ||
    { tail -20 "$OUT/train.log" >&2; echo "train_default_lifter: training failed (log: $OUT/train.log)" >&2; exit 1; }
  grep -E "^train:|100%" "$OUT/train.log" >&2 || true
  touch "$OUT/model/done"
fi
mkdir -p "$(dirname "$DEST")"
"$TP" pack-model "$OUT/model" --out "$DEST" \
  --note "scripts/train_default_lifter.sh: 10 CMU takes and 7 built-in motions (freestyle included) on h36m:S1 and $RIGS random rigs, weak (mv), each rig self-calibrated; validated on 002_04 against its triangulations"
ls -l "$DEST" >&2
echo "[default lifter] total $(($(date +%s) - start)) s (HIDDEN=$HIDDEN EPOCHS=$EPOCHS STEPS=$STEPS BATCH=$BATCH RIGS=$RIGS THREADS=$THREADS)" >&2
