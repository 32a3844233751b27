// cameras.json ("tripose-cameras"): a calibrated rig, written by
// `tripose calibrate` and read by `triangulate`, `render` and the exports.
//   {"format":"tripose-cameras","version":1,"world":"camera 0",
//    "cameras":[{"name","image_size","K","dist","R" (cam_from_world),"t" (metres)}],
//    "scale_source":"...","summary":{...}}
#pragma once

#include <string>
#include <vector>

#include "tripose/core/json.h"
#include "tripose/geometry/camera.h"

namespace tripose {

struct RigFile {
  std::string world = "camera 0";
  std::vector<Camera> cameras;
  std::string scale_source;
  Json summary = Json::object();
};

RigFile ReadCamerasFile(const std::string& path);
void WriteCamerasFile(const std::string& path, const RigFile& rig);

}  // namespace tripose
