#!/usr/bin/env bash
# libFuzzer runs of every TriPose reader, each for a bounded time.
#
# Configures BUILD (default build-fuzz) with clang and TRIPOSE_FUZZ=ON
# (coverage + ASan + UBSan, LibTorch off), builds the fuzz_* programs,
# writes a seed corpus of small valid inputs per target (the checked-in
# tests/fixtures/fuzz and tests/fixtures/import files, plus .npy files
# made here), runs each target for FUZZ_SECONDS and prints, per target, the
# executions run and the crashes found. Crash inputs land in
# BUILD/fuzz/crashes/<target>/; the grown corpus is kept in
# BUILD/fuzz/corpus/<target>/ and reused by the next run.
#
# Environment:
#   FUZZ_SECONDS         seconds per target (default 60)
#   FUZZ_TARGETS         space-separated subset, e.g. "io_bvh core_npy" (default: all)
#   TRIPOSE_FUZZ_BUILD_DIR   build folder (default build-fuzz)
#   FUZZ_TORCH           1: also the LibTorch readers: the TensorFlow.js model loader
#                        (detect_tfjs_graph; seeds: small graph models written here)
#                        and the checkpoint reader (learn_checkpoint; build folder
#                        build-fuzz-torch); the checkpoint's seed is
#                        a tiny checkpoint trained by TRIPOSE_BIN (default: the first of
#                        build-train/tripose, build/tripose that has `train`)
#   FUZZ_KEEP_GOING      1: libFuzzer fork mode, keeps fuzzing after a crash so one run
#                        collects several crash inputs (default 0: stop at the first)
#   TRIPOSE_JOBS         parallel build jobs (default 2)
#   CXX                  clang++ to use (default clang++)
# Exit status: 0 when no target crashed, 1 otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
TORCH=OFF
[ "${FUZZ_TORCH:-0}" = 1 ] && TORCH=ON
if [ $TORCH = ON ]; then BUILD=${TRIPOSE_FUZZ_BUILD_DIR:-build-fuzz-torch}; else BUILD=${TRIPOSE_FUZZ_BUILD_DIR:-build-fuzz}; fi
SECS=${FUZZ_SECONDS:-60}
ALL="core_npy io_capture io_cameras_file io_openpose io_coco io_alphapose io_mmpose io_deeplabcut io_c3d io_bvh io_asf io_amc io_calibration_toml io_joint_map io_config_toml"
[ $TORCH = ON ] && ALL="$ALL learn_checkpoint detect_tfjs_graph"
TARGETS=${FUZZ_TARGETS:-$ALL}
start=$(date +%s)

mkdir -p "$BUILD"
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER="${CXX:-clang++}" \
  -DTRIPOSE_FUZZ=ON -DTRIPOSE_WITH_TORCH=$TORCH -DTRIPOSE_BUILD_BENCHMARKS=OFF >"$BUILD/fuzz-cmake.log" 2>&1 \
  || { cat "$BUILD/fuzz-cmake.log"; exit 1; }
progs=()
for t in $TARGETS; do progs+=("fuzz_$t"); done
cmake --build "$BUILD" -j "${TRIPOSE_JOBS:-2}" --target "${progs[@]}"
build_s=$(( $(date +%s) - start ))

# Seed corpus: small valid inputs, rewritten on every run.
SEEDS="$BUILD/fuzz/seeds"
rm -rf "$SEEDS"
mkdir -p "$SEEDS"
FIX=tests/fixtures
seed() {  # seed TARGET FILE...
  local t=$1; shift
  mkdir -p "$SEEDS/$t"
  cp "$@" "$SEEDS/$t/"
}
seed io_capture "$FIX/fuzz/capture/capture.json"
seed io_cameras_file "$FIX/fuzz/cameras/cameras.json"
seed io_bvh "$FIX/fuzz/bvh/small.bvh"
seed io_asf "$FIX/fuzz/asf/small.asf"
seed io_amc "$FIX/fuzz/amc/small.amc"
seed io_joint_map "$FIX/fuzz/joint_map/map.json"
seed io_coco "$FIX/import/coco_results.json"
seed io_mmpose "$FIX/import/mmpose_video.json"
seed io_c3d "$FIX/fuzz/c3d/small.c3d"
seed io_deeplabcut "$FIX/import/deeplabcut_multi.csv"
seed io_alphapose "$FIX/import/alphapose_coco17.json" "$FIX/import/alphapose_halpe26.json"
seed io_calibration_toml "$FIX/import/calib_two_cameras.toml"
seed io_config_toml "$FIX/fuzz/config/config.toml"
mkdir -p "$SEEDS/io_openpose"
for d in openpose_body25 openpose_body25b openpose_blazepose; do
  cp "$(ls "$FIX/import/$d"/*.json | head -1)" "$SEEDS/io_openpose/$d.one.json"
  first=1
  for f in "$FIX/import/$d"/*.json; do
    [ $first = 1 ] || printf '\n--\n'
    cat "$f"; first=0
  done >"$SEEDS/io_openpose/$d.all.json"
done
mkdir -p "$SEEDS/core_npy"
python3 - "$SEEDS/core_npy" <<'PY'
import struct, sys
out = sys.argv[1]
def npy(path, descr, shape, values, fmt, major=1):
    header = "{'descr': '%s', 'fortran_order': False, 'shape': %s, }" % (descr, shape)
    pre = 10 if major == 1 else 12
    header += " " * ((64 - (pre + len(header) + 1) % 64) % 64) + "\n"
    size = struct.pack("<H", len(header)) if major == 1 else struct.pack("<I", len(header))
    with open(path, "wb") as f:
        f.write(b"\x93NUMPY" + bytes([major, 0]) + size + header.encode("latin1"))
        f.write(struct.pack("<%d%s" % (len(values), fmt), *values))
npy(out + "/kp_1x17x3_f4.npy", "<f4", "(1, 17, 3)", [float(i) for i in range(51)], "f")
npy(out + "/kp_2x17x3_f8.npy", "<f8", "(2, 17, 3)", [0.5] * 102, "d")
npy(out + "/vec_f4_v2.npy", "<f4", "(3,)", [1.0, 2.0, 3.0], "f", major=2)
npy(out + "/scalar_f8.npy", "<f8", "()", [7.0], "d")
npy(out + "/empty_f4.npy", "<f4", "(0, 17, 3)", [], "f")
PY
mkdir -p "$SEEDS/detect_tfjs_graph"
python3 - "$SEEDS/detect_tfjs_graph" <<'PY'
import json, struct, sys
out = sys.argv[1]
def model(nodes, weights, sig=True):
    m = {"format": "graph-model", "modelTopology": {"node": nodes},
         "weightsManifest": [{"paths": ["w.bin"], "weights": weights}]}
    if sig:
        m["signature"] = {"inputs": {"x": {"name": "x:0"}}, "outputs": {"y": {"name": "y:0"}}}
    return json.dumps(m).encode()
ph = {"name": "x", "op": "Placeholder", "attr": {"dtype": {"type": "DT_FLOAT"},
      "shape": {"shape": {"dim": [{"size": "1"}, {"size": "4"}, {"size": "4"}, {"size": "2"}]}}}}
conv = {"name": "y", "op": "_FusedConv2D", "input": ["x", "w", "b"],
        "attr": {"padding": {"s": "U0FNRQ=="}, "strides": {"list": {"i": ["1", "2", "2", "1"]}},
                 "fused_ops": {"list": {"s": ["Qmlhc0FkZA==", "UmVsdTY="]}}, "num_args": {"i": "1"}}}
w = [{"name": "w", "shape": [3, 3, 2, 1], "dtype": "float32", "quantization": {"dtype": "float16"}},
     {"name": "b", "shape": [1], "dtype": "float32"}]
shard = struct.pack("<18e", *[0.1] * 18) + struct.pack("<f", 0.5)
open(out + "/conv.bin", "wb").write(model([ph, {"name": "w", "op": "Const"}, {"name": "b", "op": "Const"}, conv], w)
                                    + b"\0" + shard)
ss = {"name": "y", "op": "StridedSlice", "input": ["x", "b0", "b1", "b2"],
      "attr": {"begin_mask": {"i": "3"}, "end_mask": {"i": "3"}, "new_axis_mask": {"i": "4"}}}
iw = [{"name": n, "shape": [3], "dtype": "int32"} for n in ("b0", "b1", "b2")]
open(out + "/slice.bin", "wb").write(model([ph] + [{"name": n, "op": "Const"} for n in ("b0", "b1", "b2")] + [ss], iw)
                                     + b"\0" + struct.pack("<9i", 0, 0, 0, 0, 0, 0, 1, 1, 1))
PY
if [[ " $TARGETS " == *" learn_checkpoint "* ]]; then
  # A real checkpoint of a tiny model (about 75 KB), trained here.
  TB=${TRIPOSE_BIN:-}
  if [ -z "$TB" ]; then
    for cand in "$ROOT/build-train/tripose" "$ROOT/build/tripose"; do
      if [ -x "$cand" ] && "$cand" train --help >/dev/null 2>&1; then TB=$cand; break; fi
    done
  fi
  [ -n "$TB" ] || { echo "fuzz: learn_checkpoint needs a tripose with LibTorch to make its seed (set TRIPOSE_BIN)" >&2; exit 1; }
  ck="$BUILD/fuzz/ckpt_seed"
  rm -rf "$ck"
  "$TB" synth --builtin walk,jog --builtin-seconds 1 --rig ring:2 --out "$ck/cap" >/dev/null
  "$TB" train --capture "$ck/cap" --train-seqs builtin_walk --val-seqs builtin_jog --mode supervised --model gru \
    --window 3 --hidden 8 --epochs 1 --seed 1 --threads 1 --out "$ck/model" >/dev/null 2>&1
  seed learn_checkpoint "$ck/model/last.pt"
fi

export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:allocator_may_return_null=0
export LSAN_OPTIONS=suppressions=$ROOT/scripts/lsan.supp:print_suppressions=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
fail=0
summary=()
for t in $TARGETS; do
  prog="$BUILD/fuzz/fuzz_$t"
  corpus="$BUILD/fuzz/corpus/$t"
  crashes="$BUILD/fuzz/crashes/$t"
  log="$BUILD/fuzz/logs/$t.log"
  mkdir -p "$corpus" "$crashes" "$(dirname "$log")"
  before=$(find "$crashes" -type f | wc -l)
  echo "[fuzz] $t: ${SECS}s"
  # Stops at the first crash unless FUZZ_KEEP_GOING=1; -timeout: one input
  # running over 10 s is a hang; -rss_limit_mb also caps single allocations.
  mode=()
  case $t in
    core_npy) ;;
    learn_checkpoint) mode+=(-max_len=131072) ;;
    io_bvh|io_asf|io_amc|io_calibration_toml) mode+=(-dict="$FIX/fuzz/text.dict") ;;
    *) mode+=(-dict="$FIX/fuzz/json.dict") ;;
  esac
  if [ "${FUZZ_KEEP_GOING:-0}" = 1 ]; then mode+=(-fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1); fi
  # TMPDIR: readers that take a path get a scratch folder per process there.
  set +e
  TMPDIR="$BUILD/fuzz/tmp" bash -c 'mkdir -p "$TMPDIR"; exec "$@"' _ \
    "$prog" -max_len=16384 "${mode[@]}" -max_total_time="$SECS" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$crashes/" "$corpus" "$SEEDS/${t}" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1 || true)
  if [ -z "$execs" ]; then  # a crash ends the run before the final stats
    execs=$(grep -oE '^#[0-9]+' "$log" | tail -1 | tr -d '#' || true)
  fi
  after=$(find "$crashes" -type f | wc -l)
  new=$(( after - before ))
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+' || true)
  if [ "$rc" != 0 ] || [ "$new" != 0 ]; then
    fail=1
    echo "[fuzz] $t: CRASH (rc $rc), see $log; inputs in $crashes/"
    grep -m3 -E 'ERROR: |runtime error|terminate called|deadly signal|out-of-memory' "$log" || true
  fi
  summary+=("$(printf '%-22s execs %10s  coverage %6s  new crashes %2s  corpus %5s' "$t" "${execs:-?}" \
    "${cov:-?}" "$new" "$(ls "$corpus" | wc -l)")")
done
rm -rf "$BUILD/fuzz/tmp"
echo "[fuzz] results (${SECS}s per target; build ${build_s}s):"
for s in "${summary[@]}"; do echo "  $s"; done
echo "[fuzz] total $(( $(date +%s) - start ))s"
exit $fail
