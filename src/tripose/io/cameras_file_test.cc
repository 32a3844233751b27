#include "tripose/io/cameras_file.h"

#include <unistd.h>

#include <filesystem>
#include <functional>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose {
namespace {

std::string TempFile(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("tripose_cameras_" + name + "_" + std::to_string(::getpid()) + ".json"))
      .string();
}

RigFile TwoCameraRig() {
  RigFile rig;
  for (const char* n : {"a", "b"}) {
    Camera c;
    c.name = n;
    c.width = 640;
    c.height = 480;
    c.K << 500, 0, 320, 0, 500, 240, 0, 0, 1;
    rig.cameras.push_back(c);
  }
  rig.cameras[1].cam_from_world_t = Eigen::Vector3d(1, 0, 0);
  return rig;
}

std::string ErrorOf(const std::string& path) {
  try {
    ReadCamerasFile(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(CamerasFile, RoundTrip) {
  const std::string path = TempFile("rt");
  WriteCamerasFile(path, TwoCameraRig());
  const RigFile back = ReadCamerasFile(path);
  ASSERT_EQ(back.cameras.size(), 2u);
  EXPECT_EQ(back.cameras[1].name, "b");
  EXPECT_EQ(back.cameras[1].cam_from_world_t.x(), 1.0);
  EXPECT_EQ(back.cameras[0].K(0, 2), 320.0);
  std::filesystem::remove(path);
}

// Regressions from the reliability review / fuzzing (docs/robustness.md).
TEST(CamerasFile, HostileValuesGiveErrors) {
  const std::string path = TempFile("hostile");
  WriteCamerasFile(path, TwoCameraRig());
  const Json good = ReadJsonFile(path);
  auto error_with = [&](const std::function<void(Json*)>& edit) {
    Json j = good;
    edit(&j);
    WriteJsonFile(path, j);
    return ErrorOf(path);
  };
  // "world": 1 and "scale_source": [] were nlohmann::type_error escaping the reader.
  EXPECT_NE(error_with([](Json* j) { (*j)["world"] = 1; }).find("field 'world' must be a string"), std::string::npos);
  EXPECT_NE(
      error_with([](Json* j) { (*j)["scale_source"] = Json::array(); }).find("field 'scale_source' must be a string"),
      std::string::npos);
  // image_size -3e10: float->int overflow before the positivity check.
  EXPECT_NE(error_with([](Json* j) {
              (*j)["cameras"][1]["image_size"] = {-3e10, 480};
            }).find("image_size"),
            std::string::npos);
  // Duplicated names and non-rotations.
  EXPECT_NE(error_with([](Json* j) { (*j)["cameras"][1]["name"] = "a"; }).find("duplicated camera name 'a'"),
            std::string::npos);
  EXPECT_NE(error_with([](Json* j) { (*j)["cameras"][0]["R"][0][0] = 2.0; }).find("R is not a rotation matrix"),
            std::string::npos);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace tripose
