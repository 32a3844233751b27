// libFuzzer: DeepLabCut CSV (ParseDeepLabCutCsv); every person of a file
// that parses has 17 x 3 numbers and the frames are in order.
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/deeplabcut.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  fuzz::OnlyTriposeErrors([&] {
    const DeepLabCutCsv d = ParseDeepLabCutCsv(fuzz::AsString(data, size), "fuzz.csv");
    for (size_t i = 0; i < d.results.frames.size(); ++i) {
      if (i > 0 && d.results.frames[i].frame_number <= d.results.frames[i - 1].frame_number) std::abort();
      for (const PersonDetection& p : d.results.frames[i].people)
        if (p.kp.size() != 51) std::abort();
    }
  });
  return 0;
}
