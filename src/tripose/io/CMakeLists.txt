tripose_layer(io DEPS tripose_core tripose_geometry TEST_LIBS ${OpenCV_LIBS})
