tripose_layer(io DEPS tripose_core tripose_geometry toml11::toml11 TEST_LIBS ${OpenCV_LIBS})
