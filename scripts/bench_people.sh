#!/usr/bin/env bash
# Several people in view (issue 14): synthetic 2- and 3-person scenes from
# the CMU takes in ../shared/data/cmu on a ring of 4 cameras, 2 px noise,
# crossing paths, occlusion and shuffled detection order (tripose synth
# --people N); self-calibration and triangulation of every person; scored by
# scripts/people_table.py against the truth (matching, identity switches,
# rotations, each person's P-MPJPE against a numpy DLT with the true
# matching and the true cameras). Then the time per person against a
# one-person capture of the same length (the first person's motion alone),
# run in the same script. Then the real Pose2Sim balancing trial's raw
# multi-person OpenPose folders: the participant's matching, rotations
# against the board, and the other people. About 2 minutes.
#   bash scripts/bench_people.sh [BUILD_DIR]
# Environment: OUT (default /tmp/tripose_bench_people), PYTHON (python3 with numpy).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
TP="$ROOT/${1:-build}/tripose"
[ -x "$TP" ] || { echo "bench_people: $TP not found; build first" >&2; exit 1; }
SHARED=${TRIPOSE_SHARED_DIR:-$ROOT/../shared}
CMU="$SHARED/data/cmu"
P2S="$SHARED/data/pose2sim/S00_Demo_Session"
OUT=${OUT:-/tmp/tripose_bench_people}
PY=${PYTHON:-}
if [ -z "$PY" ]; then
  for cand in python3 /usr/bin/python3; do
    if "$cand" -c "import numpy" 2>/dev/null; then PY=$cand; break; fi
  done
fi
[ -n "$PY" ] || { echo "bench_people: needs a python3 with numpy (set PYTHON)" >&2; exit 1; }
[ -d "$CMU" ] || { echo "bench_people: $CMU not found (shared data absent)" >&2; exit 1; }
rm -rf "$OUT"
mkdir -p "$OUT"
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.2f", b - a }'; }

scene() {  # NAME PEOPLE MOTION...
  local name=$1 n=$2
  shift 2
  local args=()
  for m in "$@"; do args+=(--motion "$m"); done
  local cap="$OUT/$name" one="$OUT/${name}_one"
  "$TP" synth "${args[@]}" --people "$n" --rig ring:4 --noise-px 2 --fps 50 --seed 3 --out "$cap" | sed 's/^/[synth] /' >&2
  local frames
  frames=$("$PY" -c "import json,sys; print(json.load(open(sys.argv[1]))['sequences'][0]['frames'])" "$cap/capture.json")
  "$TP" synth --motion "$1" --rig ring:4 --noise-px 2 --fps 50 --seed 3 --max-frames "$frames" --out "$one" >/dev/null
  local t0 tc tt t1 oc ot
  t0=$(now)
  "$TP" calibrate "$cap" --out "$cap.cameras.json" --quiet
  tc=$(elapsed "$t0")
  t0=$(now)
  "$TP" triangulate "$cap" --cameras "$cap.cameras.json" --out "$cap.tri" --quiet
  tt=$(elapsed "$t0")
  t1=$(now)
  "$TP" calibrate "$one" --out "$one.cameras.json" --quiet
  oc=$(elapsed "$t1")
  t1=$(now)
  "$TP" triangulate "$one" --cameras "$one.cameras.json" --out "$one.tri" --quiet
  ot=$(elapsed "$t1")
  echo "[bench] $name: $n people, $frames frames; calibrate ${tc} s, triangulate ${tt} s; one person of the same length: calibrate ${oc} s, triangulate ${ot} s"
  awk -v a="$tc" -v b="$tt" -v c="$oc" -v d="$ot" -v n="$n" \
    'BEGIN { printf "[bench] %s: time per person %.2f x the one-person capture (calibrate %.2f x, triangulate %.2f x; target <= 2)\n", "'"$name"'", (a + b) / n / (c + d), a / n / c, b / n / d }'
  "$PY" scripts/people_table.py "$cap" "$cap.cameras.json" "$cap.tri" --json "$OUT/$name.json"
}

scene two 2 "$CMU/asf_amc/01_01.amc" "$CMU/bvh/131_01.bvh"
scene three 3 "$CMU/asf_amc/01_01.amc" "$CMU/bvh/131_01.bvh" "$CMU/bvh/131_03.bvh"
scene three_b 3 "$CMU/asf_amc/09_12.amc" "$CMU/bvh/131_03.bvh" "$CMU/asf_amc/01_01.amc"
# Procedural walkers (10 s) that leave some cameras' views and come back:
# broken tracks in every camera.
scene walkers 3 builtin:walk builtin:jog builtin:walk

# The real trial: raw multi-person OpenPose folders.
TRIAL="$P2S/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial"
if [ -d "$TRIAL/pose" ]; then
  R="$OUT/p2s"
  "$TP" import openpose "$TRIAL"/pose/cam0{1,2,3,4}_json --calib "$P2S/S00_Calibration/Calib_qualisys.toml" \
    --out "$R" --quiet | sed 's/^/[import] /'
  "$TP" calibrate "$R" --out "$R.cameras.json" --quiet 2>&1 | sed 's/^/[calibrate] /' | cut -c1-200
  "$TP" triangulate "$R" --cameras "$R.cameras.json" --out "$R.tri" --quiet 2>&1 | sed 's/^/[triangulate] /' | cut -c1-200
  "$PY" - "$R" <<'PY'
import json, sys
import numpy as np
sys.path.insert(0, "scripts")
from calibration_table import cameras_of, rotation_errors
r = sys.argv[1]
names = [c["name"] for c in json.load(open(r + "/capture.json"))["cameras"]]
err = rotation_errors(cameras_of(r + ".cameras.json"), cameras_of(r + "/reference_cameras.json"), names)
print("[p2s] rotations against the board: median %.2f, max %.2f deg (target <= 2)" % (np.median(err), max(err)))
t = json.load(open(r + ".tri/triangulation.json"))
for seq, p in t["people"].items():
    for k, person in enumerate(p["people"]):
        full = all(runs and runs[0][1] == person["rows"][0] and runs[-1][2] == person["rows"][1] and
                   sum(e - s for _, s, e in runs) == person["rows"][1] - person["rows"][0]
                   for runs in person["tracks"].values())
        print("[p2s] %s person %d: cameras %s, rows %s, in every row of every camera it is seen by: %s" %
              (seq, k, sorted(person["tracks"]), person["rows"], full))
PY
fi
