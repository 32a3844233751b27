// libFuzzer: Acclaim ASF skeletons (ParseAsf); a skeleton that parses is
// posed at its rest pose (AMC with no frames is not allowed, so an empty
// motion of the right shape is built by hand).
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/asf_amc.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  fuzz::OnlyTriposeErrors([&] {
    const AsfSkeleton s = ParseAsf(fuzz::AsString(data, size), "fuzz.asf");
    AmcMotion m;
    m.frames = 1;
    m.root_values.assign(s.root_order.size(), 0.0);
    for (const AsfBone& b : s.bones) m.bone_values.emplace_back(b.dofs.size(), 0.0);
    AsfPose pose;
    AsfForwardKinematics(s, m, 0, &pose);
    if (pose.bone_end.size() != s.bones.size()) std::abort();
  });
  return 0;
}
