// libFuzzer: OpenPose per-frame JSON. The input is one or more frame
// documents separated by a line "--"; each goes through ParseOpenPoseJson,
// then the frames through the BODY_25 / BODY_25B detection and the
// main-person selection, as ReadOpenPose does for a folder.
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/openpose.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  const std::string text = fuzz::AsString(data, size);
  std::vector<DetectionFrame> frames;
  size_t start = 0;
  for (int64_t n = 0; start <= text.size() && n < 16; ++n) {
    size_t end = text.find("\n--\n", start);
    if (end == std::string::npos) end = text.size();
    fuzz::OnlyTriposeErrors([&] {
      DetectionFrame f;
      f.frame_number = n;
      f.people = ParseOpenPoseJson(text.substr(start, end - start), "frame.json");
      frames.push_back(std::move(f));
    });
    start = end + 4;
  }
  fuzz::OnlyTriposeErrors([&] { DetectOpenPoseFormat(frames, "fuzz"); });
  for (KeypointFormat f : {KeypointFormat::kBody25, KeypointFormat::kBody25B})
    fuzz::OnlyTriposeErrors([&] {
      const KeypointTrack t = SelectMainPerson(frames, f, PersonSelectOptions{}, "fuzz");
      if (t.kp2d_px.frames != static_cast<int64_t>(frames.size())) std::abort();
    });
  return 0;
}
