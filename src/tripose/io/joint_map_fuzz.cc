// libFuzzer: user joint map JSON for mocap input (ReadJointMap, docs/mocap.md).
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/motion.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  fuzz::OnlyTriposeErrors([&] { ReadJointMap(fuzz::WriteScratch("joint_map.json", data, size)); });
  return 0;
}
