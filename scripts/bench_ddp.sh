#!/usr/bin/env bash
# Data-parallel training throughput on this machine: `tripose train --nproc 1`
# against `--nproc 2` with the same global batch, the threads per process set
# so that the totals match (1 x T against 2 x T/2), plus 1 x T/2 as the
# single-process baseline at the per-process thread count.
#   scripts/bench_ddp.sh [--hidden 256] [--batch 128] [--steps 30] [--threads 2] [--window 27]
# Environment: TRIPOSE_BIN=path/to/tripose (default: build-ddp/tripose, then build/tripose).
# Prints one line per configuration and the machine's load (uptime) before and
# after, since the CPUs may be shared.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
hidden=256 batch=128 steps=30 threads=2 window=27
while [ $# -gt 0 ]; do
  case "$1" in
    --hidden) hidden="$2"; shift 2 ;;
    --batch) batch="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --threads) threads="$2"; shift 2 ;;
    --window) window="$2"; shift 2 ;;
    *) echo "bench_ddp.sh: unknown flag $1" >&2; exit 2 ;;
  esac
done
bin="${TRIPOSE_BIN:-}"
if [ -z "$bin" ]; then
  for cand in "$root/build-ddp/tripose" "$root/build/tripose"; do
    if [ -x "$cand" ]; then bin="$cand"; break; fi
  done
fi
[ -n "$bin" ] || { echo "bench_ddp.sh: no tripose binary with LibTorch; set TRIPOSE_BIN" >&2; exit 1; }
half=$(( threads / 2 > 0 ? threads / 2 : 1 ))
work="$(mktemp -d /tmp/tripose_bench_ddp.XXXXXX)"
trap 'rm -rf "$work"' EXIT
"$bin" synth --builtin walk,jog,wave --builtin-seconds 20 --seed 1 --out "$work/capture" >/dev/null 2>&1
seqs="builtin_walk,builtin_jog,builtin_wave"

echo "load before: $(uptime)"
echo "model gru hidden $hidden window $window, global batch $batch, $steps steps/epoch, epoch 2 timed (epoch 1 warms up)"
run() {  # name nproc threads_per_process
  local out="$work/$1"
  "$bin" train --capture "$work/capture" --train-seqs "$seqs" --mode supervised --model gru --window "$window" \
    --hidden "$hidden" --batch "$batch" --max-steps "$steps" --epochs 2 --seed 1 --threads "$3" \
    --nproc "$2" --progress silent --log-every 1000000 --out "$out" 2>"$out.log" ||
    { cat "$out.log" >&2; exit 1; }
  /usr/bin/python3 - "$out/metrics.jsonl" "$1" "$2" "$3" "$batch" "$steps" <<'PY'
import json, sys
path, name, nproc, threads, batch, steps = sys.argv[1:]
epochs = [json.loads(l) for l in open(path) if '"epoch"' in l]
epochs = [e for e in epochs if e.get("kind") == "epoch"]
s = epochs[-1]["seconds"]
sps = int(batch) * int(steps) / s
print(json.dumps({"config": name, "nproc": int(nproc), "threads_per_process": int(threads),
                  "epoch_seconds": round(s, 3), "train_samples_per_s": round(sps, 1),
                  "final_loss": epochs[-1]["train_loss"]}))
PY
}
run "np1_t${half}" 1 "$half"
run "np1_t${threads}" 1 "$threads"
run "np2_t${half}" 2 "$half"
echo "load after: $(uptime)"
