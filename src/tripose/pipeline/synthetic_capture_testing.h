// Test helper shared by the calibrate and triangulate command tests: the
// calibration layer's synthetic scene (calib/synthetic_scene.h) written as a
// capture, the way a user's recording arrives (intrinsics only: the capture's
// cameras have identity extrinsics).
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>

#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/temp_dir_testing.h"
#include "tripose/io/capture.h"

namespace tripose::testing {

// A fresh folder <tmp>/tripose_<prefix>_<name>_<pid> (removed first, and
// at the end of the test program unless a test failed).
inline std::string FreshTempDir(const std::string& prefix, const std::string& name) {
  const std::string d =
      (std::filesystem::temp_directory_path() / ("tripose_" + prefix + "_" + name + "_" + std::to_string(::getpid())))
          .string();
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  KeptTempDirs().push_back(d);
  return d;
}

// Writes the scene made from `so` into `dir` as sequence "walk"; *out gets
// the scene (true cameras and 3D). With `ground_truth` the capture also holds
// them as its ground_truth block (only tests and benchmarks read it).
inline void WriteSyntheticSceneCapture(const std::string& dir, const SyntheticSceneOptions& so, bool ground_truth,
                                       SyntheticScene* out) {
  *out = MakeSyntheticScene(so);
  Capture cap;
  cap.fps = so.fps;
  for (const Camera& c : out->cameras) {
    Camera k = c;
    k.cam_from_world_R.setIdentity();
    k.cam_from_world_t.setZero();
    cap.cameras.push_back(k);
  }
  CaptureSequence seq;
  seq.name = "walk";
  seq.frames = so.frames;
  cap.sequences.push_back(seq);
  if (!ground_truth) {
    WriteCapture(dir, cap, {out->sequence.kp2d_px});
    return;
  }
  GroundTruth gt;
  for (const Camera& c : out->cameras) gt.cameras[c.name] = c;
  gt.poses3d_world["walk"] = out->pose3d_world;
  WriteCapture(dir, cap, {out->sequence.kp2d_px}, &gt);
}

}  // namespace tripose::testing
