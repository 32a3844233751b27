// libFuzzer: capture.json (ReadCapture, every LoadKeypoints, ReadGroundTruth).
// The fuzzed bytes are capture.json; the folder also holds a valid (2,17,3)
// keypoint file "kp.npy" and a (2,17,3) "gt.npy" that the seeds point at.
#include <limits>

#include "tripose/core/fuzz_testing.h"
#include "tripose/core/npy.h"
#include "tripose/io/capture.h"

namespace {

void WriteFixedArrays() {
  using namespace tripose;
  std::vector<float> kp(2 * 17 * 3, 1.f);
  kp[0] = std::numeric_limits<float>::quiet_NaN();  // one missing joint
  kp[5] = 0.f;                                      // one zero confidence
  WriteNpyF32(fuzz::ScratchDir() + "/kp.npy", {2, 17, 3}, kp);
  WriteNpyF32(fuzz::ScratchDir() + "/gt.npy", {2, 17, 3}, std::vector<float>(2 * 17 * 3, 0.5f));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  static const bool ready = (WriteFixedArrays(), true);
  (void)ready;
  fuzz::WriteScratch("capture.json", data, size);
  fuzz::OnlyTriposeErrors([&] {
    const Capture cap = ReadCapture(fuzz::ScratchDir());
    for (const Camera& cam : cap.cameras)
      if (!fuzz::CameraIsFinite(cam)) std::abort();  // accepted a non-finite camera
    for (size_t s = 0; s < cap.sequences.size(); ++s)
      for (size_t c = 0; c < cap.cameras.size(); ++c)
        fuzz::OnlyTriposeErrors([&] {
          const JointArray a = cap.LoadKeypoints(static_cast<int>(s), static_cast<int>(c));
          if (a.frames != cap.sequences[s].frames) std::abort();
        });
    if (cap.has_ground_truth) {
      const GroundTruth gt = ReadGroundTruth(cap);
      for (const auto& kv : gt.cameras)
        if (!fuzz::CameraIsFinite(kv.second)) std::abort();
    }
  });
  return 0;
}
