#include "tripose/io/cameras_file.h"

#include <set>

#include <Eigen/LU>  // Matrix3d::determinant()

#include "tripose/core/error.h"
#include "tripose/io/capture.h"

namespace tripose {

RigFile ReadCamerasFile(const std::string& path) {
  const Json j = ReadJsonFile(path);
  TRIPOSE_CHECK(j.is_object() && RequireString(j, "format", path) == "tripose-cameras",
                path << ": field 'format' must be \"tripose-cameras\"");
  TRIPOSE_CHECK(RequireNumber(j, "version", path) == 1, path << ": unsupported cameras version");
  RigFile rig;
  // Optional strings; a wrong type is an Error, not nlohmann's type_error.
  if (j.contains("world")) rig.world = RequireString(j, "world", path);
  if (j.contains("scale_source")) rig.scale_source = RequireString(j, "scale_source", path);
  if (j.contains("summary")) rig.summary = j["summary"];
  const Json& cams = RequireField(j, "cameras", path);
  TRIPOSE_CHECK(cams.is_array() && !cams.empty(), path << ": 'cameras' must be a non-empty list");
  std::set<std::string> names;
  for (size_t i = 0; i < cams.size(); ++i) {
    const std::string w = path + " cameras[" + std::to_string(i) + "]";
    RequireField(cams[i], "R", w);
    RequireField(cams[i], "t", w);
    Camera c = CameraIntrinsicsFromJson(cams[i], w);
    TRIPOSE_CHECK(names.insert(c.name).second, path << ": duplicated camera name '" << c.name << "'");
    const Eigen::Matrix3d should_be_identity = c.cam_from_world_R * c.cam_from_world_R.transpose();
    TRIPOSE_CHECK(
        (should_be_identity - Eigen::Matrix3d::Identity()).norm() < 1e-4 && c.cam_from_world_R.determinant() > 0,
        w << ": R is not a rotation matrix");
    rig.cameras.push_back(c);
  }
  return rig;
}

void WriteCamerasFile(const std::string& path, const RigFile& rig) {
  Json j;
  j["format"] = "tripose-cameras";
  j["version"] = 1;
  j["world"] = rig.world;
  j["cameras"] = Json::array();
  for (const Camera& c : rig.cameras) {
    Json cj = CameraIntrinsicsToJson(c);
    Json R = Json::array();
    for (int r = 0; r < 3; ++r)
      R.push_back({c.cam_from_world_R(r, 0), c.cam_from_world_R(r, 1), c.cam_from_world_R(r, 2)});
    cj["R"] = R;
    cj["t"] = {c.cam_from_world_t.x(), c.cam_from_world_t.y(), c.cam_from_world_t.z()};
    j["cameras"].push_back(cj);
  }
  j["scale_source"] = rig.scale_source;
  j["summary"] = rig.summary;
  WriteJsonFile(path, j);
}

}  // namespace tripose
