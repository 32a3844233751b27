#!/usr/bin/env bash
# Speed of `tripose detect` (decode + crop + MoveNet + writing the
# detections; the import is left out) per model, on this machine's CPU.
#
# Input: the Pose2Sim demo's four 1080x1920 videos (100 frames each) when
# ../shared/data is there, else four synthetic 640x480 videos written here.
# For each model: all cameras in parallel with all threads, and one thread.
# Baseline in the same script: the same model in @tensorflow/tfjs (node, pure
# JavaScript CPU backend, the reference runtime), model alone, median of 3
# runs (pure JavaScript: seconds per frame), no decode. Loads (uptime) are printed with the figures.
#   bash scripts/bench_detect.sh [BUILD_DIR]     (default build)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD=${1:-build}
TP="$ROOT/$BUILD/tripose"
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
PY=
for p in python3 /usr/bin/python3; do
  if command -v "$p" >/dev/null && "$p" -c "import numpy, cv2" 2>/dev/null; then PY=$p; break; fi
done
P2S=$ROOT/../shared/data/pose2sim/S00_Demo_Session/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial/videos
if [ -f "$P2S/cam01.mp4" ]; then
  VIDEOS=("$P2S"/cam0{1,2,3,4}.mp4)
  echo "[bench_detect] input: the Pose2Sim demo's 4 videos (1080x1920, 100 frames each)"
else
  [ -n "$PY" ] || { echo "[bench_detect] needs ../shared/data or python3 with numpy and cv2" >&2; exit 1; }
  "$PY" - "$OUT" <<'PY'
import cv2, numpy as np, sys
for c in range(4):
    w = cv2.VideoWriter(f"{sys.argv[1]}/cam{c}.avi", cv2.VideoWriter_fourcc(*"MJPG"), 30, (640, 480))
    for f in range(100):
        img = np.full((480, 640, 3), 90, np.uint8)
        x = 200 + 2 * f + 20 * c
        cv2.circle(img, (x, 120), 20, (150, 170, 210), -1)
        cv2.line(img, (x, 140), (x, 280), (40, 40, 200), 24)
        cv2.line(img, (x, 280), (x - 30, 430), (120, 60, 30), 14)
        cv2.line(img, (x, 280), (x + 30, 430), (120, 60, 30), 14)
        w.write(img)
PY
  VIDEOS=("$OUT"/cam{0,1,2,3}.avi)
  echo "[bench_detect] input: 4 synthetic 640x480 videos, 100 frames each"
fi
echo "[bench_detect] $(nproc) cores; load before: $(cut -d' ' -f1-3 /proc/loadavg)"
printf '%-10s %8s %14s %14s %16s %12s\n' model input "frames/s all" "frames/s 1thr" "tfjs ms/frame" "ours vs tfjs"
for m in lightning thunder multipose; do
  rates=()
  for th in 0 1; do
    rm -rf "$OUT/det_${m}_$th"
    "$TP" detect "${VIDEOS[@]}" --out "$OUT/cap" --detections "$OUT/det_${m}_$th" --no-import --model $m \
      --threads $th --quiet >/dev/null
    rates+=("$(grep -m1 '"frames_per_second"' "$OUT/det_${m}_$th/detect.json" | tr -dc '0-9.' | awk '{printf "%.1f", $1}')")
  done
  size=$(case $m in lightning) echo 192x192;; thunder) echo 256x256;; multipose) echo 256x256;; esac)
  tf="-"
  ratio="-"
  if command -v node >/dev/null && [ -d third_party/models/node_modules/@tensorflow/tfjs ] && [ -n "$PY" ]; then
    h=${size%x*}; w=${size#*x}
    "$PY" -c "import numpy as np,sys; np.save(sys.argv[1], np.random.default_rng(0).integers(0,256,(1,$w,$h,3)).astype(np.float32))" "$OUT/in.npy"
    TFJS_REPEAT=3 node scripts/tfjs_reference.js "third_party/models/movenet/$m/model.json" "$OUT/ref.json" "$OUT/in.npy" 2>/dev/null
    tf=$("$PY" -c "import json,sys; print('%.1f' % json.load(open(sys.argv[1]))['median_ms'])" "$OUT/ref.json")
    ratio=$("$PY" -c "print('%.1fx' % ((1000.0 / $tf) and (${rates[0]} / (1000.0 / $tf))))")
  fi
  printf '%-10s %8s %14s %14s %16s %12s\n' $m $size "${rates[0]}" "${rates[1]}" "$tf" "$ratio"
done
echo "[bench_detect] load after: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "frames/s: frames detected over wall time, decode included (all cameras; 'all' = --threads 0, cameras in"
echo "parallel). tfjs: the model alone in @tensorflow/tfjs's CPU backend (node), one frame; 'ours vs tfjs' compares"
echo "our end-to-end rate (decode included) with tfjs's model-only rate."
