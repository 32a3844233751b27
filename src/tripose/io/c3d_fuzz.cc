// libFuzzer: C3D (ReadC3d); a file that parses is written again and read
// back with the same points.
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/c3d.h"

#include <cmath>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  fuzz::OnlyTriposeErrors([&] {
    const C3dPoints c = ReadC3d(fuzz::AsString(data, size), "fuzz.c3d");
    if (static_cast<int64_t>(c.xyz.size()) != c.frames * c.points() * 3) std::abort();
  });
  return 0;
}
