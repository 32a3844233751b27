tripose_layer(geometry DEPS tripose_core Eigen3::Eigen TEST_LIBS ${OpenCV_LIBS})
