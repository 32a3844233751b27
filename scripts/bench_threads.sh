#!/usr/bin/env bash
# Do threads help? `tripose calibrate` (default method) and `tripose
# triangulate --cameras` with 1 and with 2 threads, on 10,000 and 100,000
# frames x 4 views (built-in mixed motion on the H36M S1 rig, 50 fps, 5 px
# noise, 2% outliers, `--sync none`), alternating 1 and 2 threads ROUNDS
# times in fresh processes. Prints per size and command the median wall
# seconds (and the calibration's own `summary.seconds`, start-up and file
# reading left out), the ratio 1 thread / 2 threads, the stage times of the
# median calibration and the load average before the runs.
#
#   scripts/bench_threads.sh [BUILD_DIR]        (default: build)
# Environment: OUT (work folder, default /tmp/tripose_bench_threads), ROUNDS
#   (default 5), SIZES (default "10000 100000").
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD=${1:-build}
TP="$ROOT/$BUILD/tripose"
[ -x "$TP" ] || { echo "bench_threads: $TP not found; build first" >&2; exit 1; }
OUT=${OUT:-/tmp/tripose_bench_threads}
ROUNDS=${ROUNDS:-5}
SIZES=${SIZES:-10000 100000}
mkdir -p "$OUT"
load() { cut -d' ' -f1 /proc/loadavg; }
now() { date +%s.%N; }

: >"$OUT/rows.tsv"
for frames in $SIZES; do
  cap="$OUT/cap_$frames"
  if [ ! -f "$cap/capture.json" ]; then
    secs=$(awk -v f="$frames" 'BEGIN { printf "%.2f", f / 50 }')
    "$TP" synth --builtin mixed --builtin-seconds "$secs" --rig h36m:S1 --noise-px 5 --outliers 0.02 --fps 50 \
      --seed 3 --out "$cap" >/dev/null
  fi
  for ((r = 1; r <= ROUNDS; r++)); do
    for th in 1 2; do
      cams="$OUT/cam_${frames}_t$th.json"
      l=$(load)
      t0=$(now)
      "$TP" calibrate "$cap" --sync none --threads "$th" --quiet --out "$cams" 2>/dev/null
      wall=$(awk -v a="$t0" -v b="$(now)" 'BEGIN { printf "%.3f", b - a }')
      printf '%s\tcalibrate\t%s\t%s\t%s\t%s\n' "$frames" "$th" "$wall" "$l" "$cams" >>"$OUT/rows.tsv"
      l=$(load)
      t0=$(now)
      "$TP" triangulate "$cap" --cameras "$cams" --sync none --threads "$th" --quiet --out "$OUT/tri_${frames}_t$th" \
        2>/dev/null
      wall=$(awk -v a="$t0" -v b="$(now)" 'BEGIN { printf "%.3f", b - a }')
      printf '%s\ttriangulate\t%s\t%s\t%s\t-\n' "$frames" "$th" "$wall" "$l" >>"$OUT/rows.tsv"
      cp "$cams" "$OUT/cam_${frames}_t${th}_r$r.json"
    done
  done
done

/usr/bin/python3 - "$OUT" "$ROUNDS" <<'EOF'
import json, statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
rows = [l.rstrip("\n").split("\t") for l in open(f"{out}/rows.tsv")]
print("| frames | command | 1 thread (s, median) | 2 threads (s, median) | 1 / 2 | loads before |")
print("|---|---|---|---|---|---|")
for frames in sorted({r[0] for r in rows}, key=int):
    for cmd in ("calibrate", "triangulate"):
        w = {th: [float(r[3]) for r in rows if r[0] == frames and r[1] == cmd and r[2] == th] for th in ("1", "2")}
        loads = " ".join(r[4] for r in rows if r[0] == frames and r[1] == cmd)
        m1, m2 = statistics.median(w["1"]), statistics.median(w["2"])
        print(f"| {frames} | {cmd} | {m1:.3f} | {m2:.3f} | {m1 / m2:.2f}x | {loads} |")
    # The calibration's own time (no start-up or file reading) and stages.
    for th in ("1", "2"):
        runs = []
        for r in range(1, rounds + 1):
            s = json.load(open(f"{out}/cam_{frames}_t{th}_r{r}.json"))["summary"]
            runs.append((s["seconds"], s["timing_s"]))
        runs.sort(key=lambda x: x[0])
        sec, stages = runs[len(runs) // 2]
        st = ", ".join(f"{k} {v:.3f}" for k, v in sorted(stages.items(), key=lambda kv: -kv[1]) if v >= 0.005)
        print(f"{frames} frames, calibrate, {th} thread(s): summary.seconds median {sec:.3f} ({st})")
EOF
