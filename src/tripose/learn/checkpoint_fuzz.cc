// libFuzzer: a training checkpoint (ReadCheckpointInfo, the reader that
// `train --resume` and `infer` go through). Built only in a fuzz build with
// LibTorch (scripts/fuzz.sh with FUZZ_TORCH=1); LibTorch itself is Debian's
// uninstrumented library, so coverage guidance stops at its zip reader and
// the run is closer to random mutation there. A checkpoint that reads must
// say where it stopped.
#include "tripose/core/fuzz_testing.h"
#include "tripose/learn/trainer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  fuzz::OnlyTriposeErrors([&] {
    const CheckpointInfo info = ReadCheckpointInfo(fuzz::WriteScratch("checkpoint.pt", data, size));
    if (info.epoch < 0 || info.global_step < 0 || info.step_in_epoch < 0) std::abort();  // accepted nonsense
  });
  return 0;
}
