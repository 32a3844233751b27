# The batch kernel's per-lane square roots vectorise only without errno; its
# vector-typed helpers are always inlined (no vector ABI at any call).
set_source_files_properties(epipolar_batch.cc PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-Wno-psabi")
tripose_layer(geometry DEPS tripose_core Eigen3::Eigen TEST_LIBS ${OpenCV_LIBS})
