#!/usr/bin/env bash
# Lifter transfer: does the lifter hold up on motions and rigs it never saw?
#
# Weak supervision only (no 3D label reaches training): the Bandai Namco
# takes of ../shared/data/bandai1 minus the held-out contents are put on the
# Human3.6M S1 rig with detector-like noise, self-calibrated, triangulated,
# and a GRUA lifter is trained with the same steps per row:
#   before:       `mv` with the inputs and losses of earlier versions
#                 (--input-norm width, --reproj-views all,
#                 --reproj-joint-weights binary, no augmentation)
#   after:        `mv` with today's defaults (root-centred input, L_R over the
#                 other views with confidence weights, mirror and roll)
#   after-frame:  as after, each frame scaled by itself (what streaming needs)
#   after-single: as after, one frame instead of 27
#   after-speed:  as after, with playback-speed augmentation (--speed-aug 1.3)
#   supervised:   the same network and inputs against the ground truth (the
#                 baseline of the weak modes; the only rows that see 3D labels
#                 are the supervised ones)
#   rigs, rigs-single, rigs-supervised: as after, after-single and
#                 supervised, on the training takes put on S1 and on RIGS (4)
#                 more rigs drawn at random (`synth --rig random:N`, 3-6
#                 cameras), each self-calibrated and triangulated on its own
#                 and merged (`tripose merge`); the same steps
# Both are scored (the last checkpoint; nothing selected on the test data)
# on the held-out contents (kick, punch, slash, dance-short, call, respond:
# motions the training never saw), lifted from every camera of
#   S9:   another Human3.6M rig (same kind of cameras)
#   ring: a 4-camera ring of another height, distance and focal length.
# Prints one table (mm, root-relative, camera frame) and writes
# $OUT/table.json.
#
#   bash scripts/lifter_transfer.sh [BUILD_DIR]
#   HIDDEN=128 EPOCHS=3 STEPS=200 BATCH=64 THREADS=2 MAX_FRAMES=300 OUT=/tmp/x bash scripts/lifter_transfer.sh
# NPROC=2 trains each row with `--nproc 2` (data-parallel processes, each
# with THREADS threads; the global batch stays BATCH).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD=${1:-build}
TP=${TRIPOSE_BIN:-$ROOT/$BUILD/tripose}
[ -x "$TP" ] || { echo "lifter_transfer: $TP not found; build first (bash scripts/setup.sh)" >&2; exit 1; }
SHARED=${TRIPOSE_SHARED_DIR:-$ROOT/../shared}
BANDAI="$SHARED/data/bandai1"
[ -d "$BANDAI" ] || { echo "lifter_transfer: $BANDAI not found (the shared Bandai Namco takes are needed)" >&2; exit 1; }
OUT=${OUT:-/tmp/tripose_lifter_transfer}
HIDDEN=${HIDDEN:-128}
EPOCHS=${EPOCHS:-3}
STEPS=${STEPS:-200}
BATCH=${BATCH:-64}
THREADS=${THREADS:-$(nproc)}
NPROC=${NPROC:-1}
MAX_FRAMES=${MAX_FRAMES:-300}
NOISE=${NOISE:-5}
SEED=${SEED:-1}
PY=/usr/bin/python3
mkdir -p "$OUT"
start=$(date +%s)

HELD_OUT='_(kick|punch|slash|dance-short|call|respond)_'
train_args=() test_args=() train_seqs=() test_seqs=()
for f in "$BANDAI"/dataset-1_*.bvh; do
  stem=$(basename "$f" .bvh)
  if [[ $stem =~ $HELD_OUT ]]; then
    test_args+=(--motion "$f")
    test_seqs+=("$stem")
  else
    train_args+=(--motion "$f")
    train_seqs+=("$stem")
  fi
done
TRAIN=$(IFS=,; echo "${train_seqs[*]}")
TEST=$(IFS=,; echo "${test_seqs[*]}")
echo "[transfer] ${#train_seqs[@]} training takes, ${#test_seqs[@]} held-out takes" >&2

synth() {  # name rig-args motions...
  local name=$1; shift
  local cap="$OUT/$name"
  [ -f "$cap/capture.json" ] && return 0
  "$TP" synth --fps 30 --max-frames "$MAX_FRAMES" --noise-px "$NOISE" --outliers 0.02 --dropouts 0.02 \
    --seed "$SEED" --out "$cap" "$@" >"$OUT/synth_$name.log"
}
echo "[transfer] synth: training takes on h36m:S1, held-out takes on h36m:S9 and on a ring" >&2
synth train --rig h36m:S1 "${train_args[@]}"
synth test_s9 --rig h36m:S9 "${test_args[@]}"
synth test_ring --rig ring:4 --ring-radius 3 --ring-height 2.3 --ring-target-height 0.9 --focal 700 \
  --image-size 1280x720 "${test_args[@]}"

if [ ! -f "$OUT/triangulation/triangulation.json" ]; then
  echo "[transfer] calibrate + triangulate the training capture (keypoints only)" >&2
  "$TP" calibrate "$OUT/train" --out "$OUT/cameras.json" --threads "$THREADS" --quiet
  "$TP" triangulate "$OUT/train" --cameras "$OUT/cameras.json" --out "$OUT/triangulation" --threads "$THREADS" --quiet
  "$TP" eval --pred "$OUT/triangulation" --gt "$OUT/train" --cameras "$OUT/cameras.json" \
    --json "$OUT/eval_triangulation.json" --quiet
fi

RIGS=${RIGS:-4}
RIG_CAMS=(3 5 4 6 2 8 7 4)
if [ "$RIGS" -gt 0 ] && [ ! -f "$OUT/merged/capture.json" ]; then
  merge=(--capture "$OUT/train" --triangulation "$OUT/triangulation" --cameras "$OUT/cameras.json")
  names=s1
  for ((k = 1; k <= RIGS; k++)); do
    part="$OUT/rig$k"
    echo "[transfer] rig $k: the training takes on random:${RIG_CAMS[k - 1]}, calibrate + triangulate" >&2
    synth "rig$k" --rig "random:${RIG_CAMS[k - 1]}" --rig-seed $((SEED * 1000 + k)) "${train_args[@]}"
    if [ ! -f "$OUT/triangulation_rig$k/triangulation.json" ]; then
      "$TP" calibrate "$part" --out "$OUT/cameras_rig$k.json" --threads "$THREADS" --quiet
      "$TP" triangulate "$part" --cameras "$OUT/cameras_rig$k.json" --out "$OUT/triangulation_rig$k" \
        --threads "$THREADS" --quiet
      "$TP" eval --pred "$OUT/triangulation_rig$k" --gt "$part" --cameras "$OUT/cameras_rig$k.json" \
        --json "$OUT/eval_triangulation_rig$k.json" --quiet
    fi
    merge+=(--capture "$part" --triangulation "$OUT/triangulation_rig$k" --cameras "$OUT/cameras_rig$k.json")
    names+=",r$k"
  done
  "$TP" merge "${merge[@]}" --names "$names" --out "$OUT/merged" >&2
fi
# The training sequences of the merged capture: every part's.
MERGED_TRAIN=""
if [ -f "$OUT/merged/capture.json" ]; then
  MERGED_TRAIN=$("$PY" -c "import json,sys; print(','.join(s['name'] for s in json.load(open(sys.argv[1]))['sequences']))" \
    "$OUT/merged/capture.json")
fi

row_flags() {
  case $1 in
    before) echo "--mode mv --model gru --window 27 --input-norm width --reproj-views all --reproj-joint-weights binary --flip-prob 0 --rotate-deg 0" ;;
    after) echo "--mode mv --model gru --window 27" ;;
    after-frame) echo "--mode mv --model gru --window 27 --input-norm frame" ;;
    after-single) echo "--mode mv --model single --window 1" ;;
    after-speed) echo "--mode mv --model gru --window 27 --speed-aug 1.3" ;;
    supervised) echo "--mode supervised --model gru --window 27" ;;
    rigs) echo "--mode mv --model gru --window 27" ;;
    rigs-single) echo "--mode mv --model single --window 1" ;;
    rigs-supervised) echo "--mode supervised --model gru --window 27" ;;
    *) echo "lifter_transfer: unknown row $1" >&2; return 1 ;;
  esac
}
ROWS=${ROWS:-"before after after-frame after-single supervised rigs rigs-single rigs-supervised"}
for row in $ROWS; do
  flags=$(row_flags "$row")
  dir="$OUT/rows/$row"
  if [ -f "$dir/done" ]; then echo "[transfer] $row: done already ($dir)" >&2; continue; fi
  rm -rf "$dir"
  mkdir -p "$dir"
  echo "[transfer] $row: train $flags" >&2
  t0=$(date +%s)
  data=(--capture "$OUT/train" --triangulation "$OUT/triangulation" --cameras "$OUT/cameras.json" --train-seqs "$TRAIN")
  if [[ $row == rigs* ]]; then
    [ -n "$MERGED_TRAIN" ] || { echo "lifter_transfer: row $row needs RIGS > 0" >&2; exit 1; }
    data=(--capture "$OUT/merged" --triangulation "$OUT/merged/triangulation" --train-seqs "$MERGED_TRAIN")
  fi
  # shellcheck disable=SC2086
  "$TP" train "${data[@]}" $flags --hidden "$HIDDEN" --epochs "$EPOCHS" \
    --max-steps "$STEPS" --batch "$BATCH" --seed "$SEED" --threads "$THREADS" --nproc "$NPROC" --progress lines \
    --out "$dir/model" 2>&1 | grep -E "^train:" >&2
  echo "$(($(date +%s) - t0))" >"$dir/train_seconds"
  for test in test_s9 test_ring; do
    for cam in $("$PY" -c "import json,sys; print(' '.join(c['name'] for c in json.load(open(sys.argv[1]))['cameras']))" "$OUT/$test/capture.json"); do
      "$TP" infer --model "$dir/model" --checkpoint last --capture "$OUT/$test" --camera "$cam" --seqs "$TEST" \
        --out "$dir/pred_${test}_$cam" --threads "$THREADS" --quiet
      "$TP" eval --pred "$dir/pred_${test}_$cam" --gt "$OUT/$test" --camera "$cam" \
        --json "$dir/eval_${test}_$cam.json" --quiet
    done
  done
  touch "$dir/done"
done

"$PY" - "$OUT" $ROWS <<'EOF'
import json, os, sys
out, rows = sys.argv[1], sys.argv[2:]
table = []
for row in rows:
    d = os.path.join(out, "rows", row)
    if not os.path.exists(os.path.join(d, "done")):
        continue
    for test in ("test_s9", "test_ring"):
        n = 0; acc = {"mpjpe": 0.0, "n_mpjpe": 0.0, "p_mpjpe": 0.0}
        for f in sorted(os.listdir(d)):
            if f.startswith("eval_" + test + "_") and f.endswith(".json"):
                o = json.load(open(os.path.join(d, f)))["overall"]
                k = o["frames_scored"]; n += k
                for m in acc: acc[m] += o[m] * k
        table.append({"row": row, "test": test, "frames": n,
                      "train_seconds": int(open(os.path.join(d, "train_seconds")).read()),
                      **{m: acc[m] / max(n, 1) for m in acc}})
tri = json.load(open(os.path.join(out, "eval_triangulation.json")))
print("\nHeld-out Bandai contents (kick, punch, slash, dance-short, call, respond), every camera lifted alone; mm")
o = tri.get("overall", {})
if o:
    print(f"(training triangulation vs truth: MPJPE {o.get('mpjpe', float('nan')):.1f}, P-MPJPE {o.get('p_mpjpe', float('nan')):.1f})")
print(f"{'row':<16}{'test rig':<11}{'MPJPE':>8}{'N-MPJPE':>9}{'P-MPJPE':>9}{'frames':>8}{'train s':>9}")
for r in table:
    print(f"{r['row']:<16}{r['test']:<11}{r['mpjpe']:8.1f}{r['n_mpjpe']:9.1f}{r['p_mpjpe']:9.1f}{r['frames']:8d}{r['train_seconds']:9d}")
json.dump(table, open(os.path.join(out, "table.json"), "w"), indent=1)
EOF
echo "[transfer] total $(($(date +%s) - start)) s (HIDDEN=$HIDDEN EPOCHS=$EPOCHS STEPS=$STEPS BATCH=$BATCH THREADS=$THREADS NPROC=$NPROC MAX_FRAMES=$MAX_FRAMES NOISE=$NOISE RIGS=$RIGS)" >&2
