// libFuzzer: AlphaPose results JSON (ReadAlphaPose, COCO-17 or HALPE-26).
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/alphapose.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  fuzz::OnlyTriposeErrors([&] {
    const KeypointTrack t = ReadAlphaPose(fuzz::WriteScratch("alphapose-results.json", data, size));
    if (t.kp2d_px.frames != static_cast<int64_t>(t.frame_numbers.size())) std::abort();
    for (size_t i = 1; i < t.frame_numbers.size(); ++i)
      if (t.frame_numbers[i] <= t.frame_numbers[i - 1]) std::abort();
  });
  return 0;
}
