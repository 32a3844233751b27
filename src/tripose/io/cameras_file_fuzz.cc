// libFuzzer: cameras.json (ReadCamerasFile). A rig that reads must write and
// read back with the same cameras.
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/cameras_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  fuzz::OnlyTriposeErrors([&] {
    const RigFile rig = ReadCamerasFile(fuzz::WriteScratch("cameras.json", data, size));
    for (const Camera& cam : rig.cameras)
      if (!fuzz::CameraIsFinite(cam)) std::abort();  // accepted a non-finite camera
    const std::string back = fuzz::ScratchDir() + "/cameras_back.json";
    WriteCamerasFile(back, rig);
    const RigFile again = ReadCamerasFile(back);  // must not throw
    if (again.cameras.size() != rig.cameras.size()) std::abort();
    for (size_t i = 0; i < rig.cameras.size(); ++i)
      if (again.cameras[i].name != rig.cameras[i].name || again.cameras[i].width != rig.cameras[i].width) std::abort();
  });
  return 0;
}
