#!/usr/bin/env bash
# End-to-end acceptance run of the learning layer (issue 4): a Table-6-style
# ablation on captures built from the CMU takes in ../shared/data with the
# Human3.6M S1 rig, every row trained, inferred and scored by `tripose`.
#
#   scripts/ablation.sh [BUILD_DIR]          (default: build)
#
# Steps:
#   1. `tripose synth` of 10 CMU takes on the H36M S1 rig at 50 fps with
#      2 px noise and 1% outliers (one capture, one sequence per take);
#   2. `tripose calibrate` + `tripose triangulate` (default method; the
#      pseudo ground truth of the mv modes, no 3D labels);
#   3. one `tripose train` per row on the training takes;
#   4. `tripose infer` on the held-out takes from each of the 4 cameras,
#      `tripose eval` against the ground truth; the row's figures are over
#      all 4 cameras' frames.
# Takes: train 01_01 09_12 131_01 001_08 002_01 005_02; test (held out, never
# trained or validated on) 131_03 002_04; unpaired 3D motion for up3d
# 131_02 002_03 (only their 3D is used, by the critic).
# No row selects a checkpoint on the test takes: every row is scored with its
# last checkpoint.
#
# Environment (defaults in brackets):
#   OUT [/tmp/tripose_ablation]  work folder; table in $OUT/table.txt, JSON in $OUT/table.json
#   HIDDEN [128]  GRU/FC width (1024 is the paper's size; 128 fits this CPU)
#   EPOCHS [4]  STEPS [150] (steps per epoch)  BATCH [128]  THREADS [nproc]  SEED [1]
#   TRIPOSE_BIN [BUILD_DIR/tripose]  the binary to run
#   ROWS [all]  space-separated row names to run (see ROW_NAMES below)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD=${1:-build}
TP=${TRIPOSE_BIN:-$ROOT/$BUILD/tripose}
[ -x "$TP" ] || { echo "ablation: $TP not found; build first (bash scripts/setup.sh)" >&2; exit 1; }
"$TP" train --help >/dev/null 2>&1 || { echo "ablation: $TP has no train command (build with TRIPOSE_WITH_TORCH=ON)" >&2; exit 1; }
SHARED=${TRIPOSE_SHARED_DIR:-$ROOT/../shared}
CMU="$SHARED/data/cmu"
[ -d "$CMU" ] || { echo "ablation: $CMU not found (the shared CMU data is needed)" >&2; exit 1; }
OUT=${OUT:-/tmp/tripose_ablation}
HIDDEN=${HIDDEN:-128}
EPOCHS=${EPOCHS:-4}
STEPS=${STEPS:-150}
BATCH=${BATCH:-128}
THREADS=${THREADS:-$(nproc)}
SEED=${SEED:-1}
PY=/usr/bin/python3
mkdir -p "$OUT"
start=$(date +%s)

TRAIN=01_01,09_12,131_01,001_08,002_01,005_02
TEST=131_03,002_04
CAMERAS=(54138969 55011271 58860488 60457274)

CAP="$OUT/capture"
if [ ! -f "$CAP/capture.json" ]; then
  echo "[ablation] synth: 10 CMU takes on the H36M S1 rig, 2 px noise, 1% outliers" >&2
  "$TP" synth --rig h36m:S1 --fps 50 --noise-px 2 --outliers 0.01 --seed "$SEED" --out "$CAP" \
    --motion "$CMU/asf_amc/01_01.amc" --motion "$CMU/asf_amc/09_12.amc" \
    --motion "$CMU/bvh/131_01.bvh" --motion "$CMU/bvh/131_02.bvh" --motion "$CMU/bvh/131_03.bvh" \
    --motion "$CMU/bvh_retargeted/001_08.bvh" --motion "$CMU/bvh_retargeted/002_01.bvh" \
    --motion "$CMU/bvh_retargeted/002_03.bvh" --motion "$CMU/bvh_retargeted/002_04.bvh" \
    --motion "$CMU/bvh_retargeted/005_02.bvh" >"$OUT/synth.log"
fi
if [ ! -f "$OUT/triangulation/triangulation.json" ]; then
  echo "[ablation] calibrate + triangulate (keypoints only)" >&2
  "$TP" calibrate "$CAP" --out "$OUT/cameras.json" --threads "$THREADS" --quiet
  "$TP" triangulate "$CAP" --cameras "$OUT/cameras.json" --out "$OUT/triangulation" --threads "$THREADS" --quiet
  "$TP" eval --pred "$OUT/triangulation" --gt "$CAP" --cameras "$OUT/cameras.json" --json "$OUT/eval_triangulation.json" \
    | tee "$OUT/eval_triangulation.txt" >&2
fi

# name | flags
ROW_NAMES="single-LT single-LT+LR gru27-LT gru27-LT+LR gru27-supervised gru27-mv-reproj tcn27-LT+LR gru27-up3d gru27-mv+camnet"
row_flags() {
  case $1 in
    single-LT) echo "--model single --window 1 --mode mv-triang" ;;
    single-LT+LR) echo "--model single --window 1 --mode mv" ;;
    gru27-LT) echo "--model gru --window 27 --mode mv-triang" ;;
    gru27-LT+LR) echo "--model gru --window 27 --mode mv" ;;
    gru27-supervised) echo "--model gru --window 27 --mode supervised" ;;
    gru27-mv-reproj) echo "--model gru --window 27 --mode mv-reproj" ;;
    tcn27-LT+LR) echo "--model tcn --window 27 --mode mv" ;;
    gru27-up3d) echo "--model gru --window 27 --mode up3d --unpaired-seqs 131_02,002_03" ;;
    gru27-mv+camnet) echo "--model gru --window 27 --mode mv+camnet" ;;
    *) echo "ablation: unknown row $1" >&2; return 1 ;;
  esac
}

for row in ${ROWS:-$ROW_NAMES}; do
  flags=$(row_flags "$row")
  dir="$OUT/rows/$row"
  if [ -f "$dir/done" ]; then echo "[ablation] $row: done already ($dir)" >&2; continue; fi
  rm -rf "$dir"
  mkdir -p "$dir"
  echo "[ablation] $row: train $flags" >&2
  t0=$(date +%s)
  # shellcheck disable=SC2086
  "$TP" train --capture "$CAP" --triangulation "$OUT/triangulation" --cameras "$OUT/cameras.json" \
    --train-seqs "$TRAIN" $flags --hidden "$HIDDEN" --epochs "$EPOCHS" --max-steps "$STEPS" --batch "$BATCH" \
    --seed "$SEED" --threads "$THREADS" --progress lines --out "$dir/model" 2>&1 | grep -E "^train:|epoch [0-9]+/[0-9]+ .*100%" >&2
  t1=$(date +%s)
  for cam in "${CAMERAS[@]}"; do
    "$TP" infer --model "$dir/model" --checkpoint last --capture "$CAP" --camera "$cam" --seqs "$TEST" \
      --out "$dir/pred_$cam" --threads "$THREADS" --quiet
    "$TP" eval --pred "$dir/pred_$cam" --gt "$CAP" --camera "$cam" --json "$dir/eval_$cam.json" --quiet
  done
  echo "$((t1 - t0))" >"$dir/train_seconds"
  touch "$dir/done"
done

"$PY" - "$OUT" $ROW_NAMES <<'EOF'
import json, os, sys
out, rows = sys.argv[1], sys.argv[2:]
table = []
for row in rows:
    d = os.path.join(out, "rows", row)
    if not os.path.exists(os.path.join(d, "done")):
        continue
    n = 0; acc = {"mpjpe": 0.0, "n_mpjpe": 0.0, "p_mpjpe": 0.0}
    for f in sorted(os.listdir(d)):
        if f.startswith("eval_") and f.endswith(".json"):
            o = json.load(open(os.path.join(d, f)))["overall"]
            k = o["frames_scored"]; n += k
            for m in acc: acc[m] += o[m] * k
    opts = json.load(open(os.path.join(d, "model", "options.json")))["train"]
    secs = int(open(os.path.join(d, "train_seconds")).read())
    table.append({"row": row, "frames": n, "train_seconds": secs,
                  **{m: acc[m] / max(n, 1) for m in acc}, "options": opts})
print("\nAblation on held-out CMU takes 131_03, 002_04 (H36M S1 rig, 4 cameras; mm, root-relative)")
print(f"{'row':<20}{'MPJPE':>8}{'N-MPJPE':>9}{'P-MPJPE':>9}{'frames':>8}{'train s':>9}")
for r in table:
    print(f"{r['row']:<20}{r['mpjpe']:8.1f}{r['n_mpjpe']:9.1f}{r['p_mpjpe']:9.1f}{r['frames']:8d}{r['train_seconds']:9d}")
by = {r["row"]: r for r in table}
def cmp(a, b, what):
    if a in by and b in by:
        x, y = by[a]["mpjpe"], by[b]["mpjpe"]
        print(f"  {what}: {a} {x:.1f} mm vs {b} {y:.1f} mm -> {'yes' if x < y else 'NO'}")
print("Expected directions (paper, Table 6):")
cmp("gru27-LT+LR", "single-LT+LR", "temporal beats single-frame (L_T+L_R)")
cmp("gru27-LT", "single-LT", "temporal beats single-frame (L_T)")
cmp("gru27-LT+LR", "gru27-LT", "L_T+L_R beats L_T (27 frames)")
cmp("single-LT+LR", "single-LT", "L_T+L_R beats L_T (single frame)")
if "gru27-LT+LR" in by and "gru27-supervised" in by:
    r = by["gru27-LT+LR"]["mpjpe"] / by["gru27-supervised"]["mpjpe"]
    print(f"  weakly supervised within 1.25x of supervised: {r:.2f}x -> {'yes' if r <= 1.25 else 'NO'}")
json.dump(table, open(os.path.join(out, "table.json"), "w"), indent=1)
EOF
echo "[ablation] total $(( $(date +%s) - start )) s (HIDDEN=$HIDDEN EPOCHS=$EPOCHS STEPS=$STEPS BATCH=$BATCH THREADS=$THREADS)" >&2
