tripose_layer(learn DEPS tripose_io tripose_geometry ${TORCH_LIBRARIES} OpenMP::OpenMP_CXX)

# c10d process groups (TCPStore + ProcessGroupGloo) for data-parallel
# training (learn/distributed.h): exported by libtorch_cpu when LibTorch was
# built with USE_DISTRIBUTED and Gloo; the Gloo headers come from libgloo-dev
# on Debian. Without them the trainer runs single-process only.
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_LIBRARIES ${TORCH_LIBRARIES})
set(CMAKE_REQUIRED_QUIET ON)
check_cxx_source_compiles([=[
#ifndef USE_C10D_GLOO
#error "LibTorch was built without Gloo"
#endif
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
void Use() {
  c10d::TCPStoreOptions so;
  auto store = c10::make_intrusive<c10d::TCPStore>("127.0.0.1", so);
  auto o = c10d::ProcessGroupGloo::Options::create();
  o->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
  c10d::ProcessGroupGloo pg(store, 0, 1, o);
}
int main() { return 0; }
]=] TRIPOSE_HAVE_C10D)
unset(CMAKE_REQUIRED_LIBRARIES)
unset(CMAKE_REQUIRED_QUIET)
if(TRIPOSE_HAVE_C10D)
  message(STATUS "c10d with Gloo found: data-parallel training enabled")
  # Only distributed.cc sees c10d; the others ask HaveC10d() at run time.
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/distributed.cc PROPERTIES COMPILE_DEFINITIONS TRIPOSE_HAVE_C10D=1)
else()
  message(STATUS "c10d/Gloo not usable (install libgloo-dev?): data-parallel training disabled")
endif()

# The shipped default lifter (models/lifter/default.pt, committed; trained by
# scripts/train_default_lifter.sh): `tripose infer` without --model finds it
# here in a build tree; an installed tripose looks in
# <prefix>/share/tripose/models (learn/trainer.h DefaultLifterModel).
target_compile_definitions(tripose_learn PRIVATE TRIPOSE_SOURCE_MODELS_DIR="${CMAKE_SOURCE_DIR}/models")
