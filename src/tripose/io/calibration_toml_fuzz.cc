// libFuzzer: Pose2Sim / anipose calibration TOML (ParseCalibrationToml). A
// calibration that parses must write and parse back with the same cameras.
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/calibration_toml.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  fuzz::OnlyTriposeErrors([&] {
    const TomlCalibration c = ParseCalibrationToml(fuzz::AsString(data, size), "fuzz.toml");
    for (const Camera& cam : c.cameras)
      if (!fuzz::CameraIsFinite(cam)) std::abort();  // accepted a non-finite camera
    const TomlCalibration back = ParseCalibrationToml(CalibrationTomlToString(c), "roundtrip.toml");
    if (back.cameras.size() != c.cameras.size()) std::abort();
    for (size_t i = 0; i < c.cameras.size(); ++i)
      if (back.cameras[i].name != c.cameras[i].name || back.cameras[i].width != c.cameras[i].width ||
          back.cameras[i].K != c.cameras[i].K)
        std::abort();
  });
  return 0;
}
