// libFuzzer: MMPose prediction JSON (ParseMmposeJson, all three layouts),
// then the main-person selection on what it accepted, as ReadMmpose does.
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/mmpose.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  const std::string text = fuzz::AsString(data, size);
  fuzz::OnlyTriposeErrors([&] {
    const ParsedResults r = ParseMmposeJson(ParseJson(text, "results_000012.json"), "results_000012.json", "auto");
    if (r.frames.empty()) std::abort();
    const size_t numbers = 3 * static_cast<size_t>(KeypointCount(r.format));
    for (size_t i = 0; i < r.frames.size(); ++i) {
      if (i > 0 && r.frames[i].frame_number <= r.frames[i - 1].frame_number) std::abort();
      for (const PersonDetection& p : r.frames[i].people)
        if (p.kp.size() != numbers) std::abort();
    }
    const KeypointTrack t = SelectMainPerson(r.frames, r.format, PersonSelectOptions{}, "fuzz");
    if (t.kp2d_px.frames != static_cast<int64_t>(r.frames.size())) std::abort();
  });
  return 0;
}
