// libFuzzer: the .npy reader (ParseNpy) and ReadJointArray on arbitrary bytes.
// An array that parses must survive a serialise/parse round trip unchanged.
#include <cstring>

#include "tripose/core/fuzz_testing.h"
#include "tripose/core/joint_array.h"
#include "tripose/core/npy.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  fuzz::OnlyTriposeErrors([&] {
    const NpyArray a = ParseNpy(fuzz::AsString(data, size), "fuzz.npy");
    if (static_cast<int64_t>(a.AsFloat32().size()) != a.size()) std::abort();
    const NpyArray b = ParseNpy(SerializeNpy(a), "roundtrip.npy");
    if (b.shape != a.shape || b.dtype != a.dtype) std::abort();
    if (a.f32.size() != b.f32.size() || a.f64.size() != b.f64.size()) std::abort();
    if ((!a.f32.empty() && std::memcmp(a.f32.data(), b.f32.data(), a.f32.size() * 4) != 0) ||
        (!a.f64.empty() && std::memcmp(a.f64.data(), b.f64.data(), a.f64.size() * 8) != 0))
      std::abort();
  });
  fuzz::OnlyTriposeErrors([&] {
    const JointArray j = ReadJointArray(fuzz::WriteScratch("kp.npy", data, size), 3);
    if (static_cast<int64_t>(j.data.size()) != j.frames * kNumJoints * 3) std::abort();
  });
  return 0;
}
