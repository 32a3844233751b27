// libFuzzer: Acclaim AMC motions (ParseAmc) against a fixed two-bone ASF
// skeleton, then forward kinematics of the first and last frames.
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/asf_amc.h"

namespace {

const char* kAsf = R"(:version 1.10
:name FUZZ
:units
  mass 1.0
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name femur
     direction 0 -1 0
     length 4
     axis 0 0 30 XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-60.0 70.0)
  end
  begin
     id 2
     name tibia
     direction 0 -1 0
     length 3
     axis 0 0 30 XYZ
    dof rx
    limits (-10.0 170.0)
  end
:hierarchy
  begin
    root femur
    femur tibia
  end
)";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  static const AsfSkeleton skeleton = ParseAsf(kAsf, "fixed.asf");
  fuzz::OnlyTriposeErrors([&] {
    const AmcMotion m = ParseAmc(fuzz::AsString(data, size), "fuzz.amc", skeleton);
    AsfPose pose;
    for (int64_t f : {int64_t{0}, m.frames - 1})
      if (f >= 0 && f < m.frames) AsfForwardKinematics(skeleton, m, f, &pose);
  });
  return 0;
}
