# A program that uses the installed TriPose package:
#   cmake -S examples/calibrate_triangulate -B ex -DCMAKE_PREFIX_PATH=<prefix>
#   cmake --build ex && ex/calibrate_triangulate
cmake_minimum_required(VERSION 3.18)
project(tripose_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(tripose REQUIRED)
add_executable(calibrate_triangulate main.cc)
target_link_libraries(calibrate_triangulate PRIVATE tripose::calib)
