# 2D pose detection from video (LibTorch): the TensorFlow.js graph-model
# loader (tfjs_graph) and MoveNet on it (movenet). Built with the learning
# layer only (TRIPOSE_WITH_TORCH).
tripose_layer(detect DEPS tripose_io tripose_core ${TORCH_LIBRARIES} ${OpenCV_LIBS})
# Where scripts/vendor_models.sh puts the MoveNet models (the build tree's
# default; an installed tripose looks in <prefix>/share/tripose/models).
target_compile_definitions(tripose_detect PRIVATE TRIPOSE_MODELS_DIR="${CMAKE_SOURCE_DIR}/third_party/models")
