#!/usr/bin/env bash
# Runs every ```bash block of docs/walkthrough.md, in order, in one shell from
# the project's root, and checks that the files the page promises exist.
#   scripts/check_walkthrough.sh [BUILD_DIR]   (default: build)
# Skips (exit 0 with a message) when ../shared/data/pose2sim is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
if [ ! -d ../shared/data/pose2sim/S00_Demo_Session ]; then
  echo "check_walkthrough: ../shared/data/pose2sim absent; skipped"; exit 0
fi
script=$(mktemp /tmp/walkthrough.XXXXXX.sh)
awk '/^```bash$/{on=1; next} /^```$/{on=0} on' docs/walkthrough.md >"$script"
# The page uses build/; point it at BUILD_DIR.
sed -i "s|\$PWD/build:|\$PWD/$BUILD:|" "$script"
rm -rf walkthrough_out
start=$(date +%s)
bash -euo pipefail -x "$script"
W=walkthrough_out
for f in balancing/capture.json cameras.json triangulation/triangulation.json \
    triangulation/S00_P00_T01_BalancingTrial/pose3d_world.npy balancing.trc balancing.bvh balancing.csv \
    Calib_tripose.toml model/options.json model/last.pt pred/S00_P00_T01_BalancingTrial.npy \
    pred_mono/S00_P00_T01_BalancingTrial.npy pred_mono/capture/capture.json \
    cam01_2d.mp4 balancing_3d.mp4 balancing.html triangulation_from_config/triangulation.json \
    balancing.filtered.npy balancing.filtered.npy.filter.json balancing_filtered.trc balancing.c3d \
    session/session.json session/Calib_tripose.toml \
    session/S00_P00_T01_BalancingTrial/S00_P00_T01_BalancingTrial.trc \
    session/S00_P00_T00_StaticTrial/S00_P00_T00_StaticTrial.c3d \
    session/S00_P00_T00_StaticTrial/S00_P00_T00_StaticTrial_h36m.trc \
    triangulation/S00_P00_T01_BalancingTrial/keypoints_full.npy; do
  [ -s "$W/$f" ] || { echo "check_walkthrough: $W/$f missing or empty" >&2; exit 1; }
done
# The session's world against the board calibration (scripts/check_world.py,
# numpy): the vertical within 2 deg, the TRC through the TOML within the
# calibration's reprojection + 1 px.
PY=""
for cand in python3 /usr/bin/python3; do
  if "$cand" -c "import numpy" 2>/dev/null; then PY=$cand; break; fi
done
if [ -n "$PY" ]; then
  "$PY" scripts/check_world.py $W/session ../shared/data/pose2sim/S00_Demo_Session/S00_Calibration/Calib_qualisys.toml \
      --max-vertical-deg 2 --max-reproj-over-calib-px 1 >$W/check_world.json ||
    { cat $W/check_world.json; echo "check_walkthrough: the session's world fails its bounds" >&2; exit 1; }
  echo "check_walkthrough: session world within bounds ($W/check_world.json)"
else
  echo "check_walkthrough: no python3 with numpy; the world check is skipped"
fi
echo "check_walkthrough: every block ran and every promised file exists ($(( $(date +%s) - start )) s)"
