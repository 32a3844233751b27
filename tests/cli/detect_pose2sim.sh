#!/usr/bin/env bash
# The built-in detector on real video: the Pose2Sim demo's four videos
# (../shared/data) through `tripose detect --model thunder`, then
# `tripose calibrate` from our own detections; scripts/check_detect.py (numpy
# and the files only) bounds the 2D distance to the shipped OpenPose
# detections (median <= 20 px per camera, on 1080x1920 frames) and the
# relative rotations against the board calibration (median <= 2 deg).
# Skipped (exit 77) without the data, the vendored models or numpy.
#   detect_pose2sim.sh TRIPOSE SOURCE_DIR SHARED_DIR
set -euo pipefail
TP=$1 SRC=$2 SHARED=$3
P2S=$SHARED/data/pose2sim/S00_Demo_Session
TRIAL=$P2S/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial
if [ ! -f "$TRIAL/videos/cam01.mp4" ]; then echo "skip: $TRIAL/videos absent"; exit 77; fi
if [ ! -f "$SRC/third_party/models/movenet/thunder/model.json" ]; then echo "skip: MoveNet not vendored"; exit 77; fi
PY=
for p in python3 /usr/bin/python3; do
  if command -v "$p" >/dev/null && "$p" -c "import numpy" 2>/dev/null; then PY=$p; break; fi
done
if [ -z "$PY" ]; then echo "skip: no python3 with numpy"; exit 77; fi
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
"$TP" detect "$TRIAL"/videos/cam0{1,2,3,4}.mp4 --out "$W/cap" --calib "$P2S/S00_Calibration/Calib_qualisys.toml" \
  --model thunder --quiet | head -8
"$TP" calibrate "$W/cap" --out "$W/cameras.json" --quiet 2>/dev/null
"$PY" "$SRC/scripts/check_detect.py" --detections "$W/cap.detections" \
  --openpose cam01="$TRIAL/pose/cam01_json" cam02="$TRIAL/pose/cam02_json" cam03="$TRIAL/pose/cam03_json" \
  cam04="$TRIAL/pose/cam04_json" --cameras "$W/cameras.json" --reference "$W/cap/reference_cameras.json" \
  --max-median-px 20 --max-rotation-deg 2

# A Pose2Sim project with videos only (no detections): `tripose session`
# detects them, calibrates from them and exports a TRC.
mkdir -p "$W/proj/calibration" "$W/proj/T01/videos"
cp "$P2S/S00_Calibration/Calib_qualisys.toml" "$W/proj/calibration/Calib.toml"
for c in cam01 cam02 cam03 cam04; do ln -s "$TRIAL/videos/$c.mp4" "$W/proj/T01/videos/$c.mp4"; done
"$TP" session "$W/proj" --out "$W/sess" --world camera0 --quiet 2>"$W/session.err" || { cat "$W/session.err"; exit 1; }
ls "$W"/sess/T01/*.trc >/dev/null || { echo "session wrote no TRC"; ls -R "$W/sess"; exit 1; }
test -f "$W/sess/detections/T01/cam01.json" || { echo "session kept no detections"; exit 1; }
echo "session from videos: $(ls "$W"/sess/T01/*.trc | head -1)"

# `import video` is `detect` with the flags both share.
"$TP" import video "$TRIAL/videos/cam01.mp4" "$TRIAL/videos/cam02.mp4" --out "$W/iv" --fov 50 --quiet >/dev/null 2>&1
test -f "$W/iv/capture.json" && test -f "$W/iv.detections/cam02.json" || { echo "import video wrote no capture"; exit 1; }
if "$TP" import video "$TRIAL/videos/cam01.mp4" --out "$W/iv2" --format coco17 2>"$W/iv2.err"; then
  echo "import video accepted --format"; exit 1
fi
grep -q "not used with videos" "$W/iv2.err" || { cat "$W/iv2.err"; exit 1; }
echo "import video: ok"
