#!/usr/bin/env bash
# Integrity at the command line (issue 11), run by ctest as cli/integrity:
# empty --out, --config checks, file-size limit, folder locks, FIFOs in a
# capture, frame-rate bounds, and the replay of a written configuration.
# Usage: integrity.sh TRIPOSE_BINARY
set -u
T=$1
W=$(mktemp -d /tmp/tripose_cli_integrity_XXXXXX)
trap 'rm -rf "$W"' EXIT
cd "$W"
fails=0
# check NAME WANT_RC PATTERN -- command...: the exit status and one stderr line.
check() {
  local name=$1 want=$2 pattern=$3
  shift 4
  "$@" >"$W/out.txt" 2>"$W/err.txt"
  local rc=$?
  if [ "$rc" != "$want" ] || { [ -n "$pattern" ] && ! grep -q -- "$pattern" "$W/err.txt"; }; then
    echo "FAIL $name: exit $rc (want $want), stderr:"; sed 's/^/  /' "$W/err.txt"
    fails=$((fails + 1))
  else
    echo "ok   $name: $(head -c 200 "$W/err.txt" | head -1)"
  fi
}

"$T" synth --builtin walk --builtin-seconds 2 --rig ring:4 --out cap >/dev/null || { echo "synth failed"; exit 1; }

# --out '' is an error (calibrate used to run and write nothing).
check out_empty_calibrate 2 "--out must not be empty" -- "$T" calibrate cap --out ''
check out_empty_triangulate 2 "--out must not be empty" -- "$T" triangulate cap --out ''
check out_empty_synth 2 "--out must not be empty" -- "$T" synth --builtin walk --out ''

# --config: unknown keys (with the nearest), wrong types, not TOML.
printf 'min_confidance = 0.3\n' >typo.toml
check config_unknown_key 2 "unknown key 'min_confidance' (did you mean 'min-confidence'?)" -- \
  "$T" calibrate cap --out c.json --config typo.toml
printf 'threads = "two"\n' >type.toml
check config_wrong_type 2 "key 'threads' must be a whole number, got a string" -- \
  "$T" calibrate cap --out c.json --config type.toml
head -c 300 /dev/urandom >random.toml
check config_random_bytes 2 "invalid TOML" -- "$T" calibrate cap --out c.json --config random.toml
printf 'threads = = 2\n' >syntax.toml
check config_syntax 2 "invalid TOML (line 1" -- "$T" calibrate cap --out c.json --config syntax.toml
[ -e c.json ] && { echo "FAIL: a refused config still wrote c.json"; fails=$((fails + 1)); }
# The configuration a command writes replays through the same checks.
check config_replay 0 "" -- "$T" synth --config cap/synth_config.toml --out cap_replay
cmp -s cap/builtin_walk/cam0.npy cap_replay/builtin_walk/cam0.npy || { echo "FAIL: replay differs"; fails=$((fails + 1)); }
# calibrate's written configuration replays too (an unset --subject-height
# was written as "" and refused).
check calibrate_for_replay 0 "" -- "$T" calibrate cap --out cal.json --sync none --quiet
check calibrate_replay 0 "" -- "$T" calibrate cap --config cal.json.config.toml --out cal_replay.json --quiet

# Bounds before allocation.
check synth_fps 1 "fps must be in \[0, 1000\] Hz" -- "$T" synth --builtin walk --fps 1e9 --out big

# A second writer of the same folder gets an error at once (flock(1) holds
# the lock that tripose takes on <parent>/.<name>.lock).
check lock_triangulate 1 "tri: another process is writing this folder" -- flock .tri.lock "$T" triangulate cap --out tri
check lock_import 1 "another process is writing this folder" -- flock .cap.lock "$T" synth --builtin walk --out cap
[ -e tri ] && { echo "FAIL: the refused triangulate wrote tri"; fails=$((fails + 1)); }
check triangulate 0 "" -- "$T" triangulate cap --out tri --quiet

# ulimit -f: a clean error (EFBIG), not a silent SIGXFSZ; no partial file.
check ulimit_export 1 "write failed (File too large; the file-size limit (ulimit -f)" -- \
  bash -c "ulimit -f 1; exec '$T' export tri/builtin_walk/pose3d_world.npy --out walk.trc"
ls walk.trc* >/dev/null 2>&1 && { echo "FAIL: export left walk.trc*"; fails=$((fails + 1)); }

# A re-run of synth stopped half-way (the file-size limit stops it while it
# writes the longer sequence) leaves the old capture as it was.
before=$(cd cap && find . -type f | sort | xargs md5sum)
check stopped_synth 1 "file-size limit" -- \
  bash -c "ulimit -f 40; exec '$T' synth --builtin walk,jog --builtin-seconds 30 --rig ring:4 --out cap"
after=$(cd cap && find . -type f | sort | xargs md5sum)
[ "$before" = "$after" ] || { echo "FAIL: the stopped synth changed cap/"; fails=$((fails + 1)); }
ls -a | grep -q "staging" && { echo "FAIL: a staging folder was left"; fails=$((fails + 1)); }

# A FIFO as a keypoint file used to block forever.
mkfifo cap/builtin_walk/fifo.npy
python3 - <<'PY'
import json
p = "cap/capture.json"
j = json.load(open(p))
j["sequences"][0]["keypoints"]["cam0"] = "builtin_walk/fifo.npy"
json.dump(j, open(p, "w"))
PY
check fifo_keypoints 1 "not a regular file" -- timeout 60 "$T" calibrate cap --out c.json

echo "cli/integrity: $fails failure(s)"
[ "$fails" = 0 ]
