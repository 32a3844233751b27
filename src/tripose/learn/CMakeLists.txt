tripose_layer(learn DEPS tripose_io tripose_geometry ${TORCH_LIBRARIES})
