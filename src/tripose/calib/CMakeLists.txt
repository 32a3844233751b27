tripose_layer(calib DEPS tripose_geometry Ceres::ceres TEST_LIBS ${OpenCV_LIBS})
