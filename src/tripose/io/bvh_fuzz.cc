// libFuzzer: BVH (ParseBvh), then forward kinematics of the first and last
// frames of a motion that parses.
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  fuzz::OnlyTriposeErrors([&] {
    const BvhMotion m = ParseBvh(fuzz::AsString(data, size), "fuzz.bvh");
    if (static_cast<int64_t>(m.values.size()) != m.frames * m.num_channels) std::abort();
    std::vector<Eigen::Vector3d> positions;
    std::vector<Eigen::Matrix3d> rotations;
    for (int64_t f : {int64_t{0}, m.frames - 1})
      if (f >= 0 && f < m.frames) {
        BvhForwardKinematics(m, f, &positions, &rotations);
        if (positions.size() != m.joints.size()) std::abort();
      }
  });
  return 0;
}
