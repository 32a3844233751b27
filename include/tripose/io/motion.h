// Motion inputs for `tripose synth`: mocap files mapped to the H36M-17
// skeleton, in metres, world Z up (docs/mocap.md).
//
// LoadMotion() reads
//   - BVH (.bvh): the CMU skeletons in MotionBuilder naming (Hips, LeftUpLeg,
//     LeftLeg, LeftFoot, Spine1, Neck, Head, LeftArm, LeftForeArm, LeftHand ...)
//     or 3dsMax naming (LeftHip, LeftKnee, LeftAnkle, lowerneck, Head,
//     LeftShoulder, LeftElbow, LeftWrist ...), and the iClone CC rig
//     (CC_Base_* names, centimetres); detected from the joint names;
//   - ASF/AMC (.amc): the CMU ASF skeleton; the .asf is options.asf_path,
//     or "<subject>.asf" / the only .asf beside the .amc;
//   - (F,17,3) .npy already in H36M order, metres, world Z up.
// A joint map file (options.joint_map_path) overrides the built-in maps for
// BVH and ASF/AMC input; its format is in docs/mocap.md.
//
// World frame: mocap files are Y up; positions are rotated by +90 degrees
// about X, (x, y, z) -> (x, -z, y), a proper rotation, so the result is
// right-handed with Z up. Nothing is re-centred: the floor stays where the
// capture put it (z = 0 for the CMU data).
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "tripose/core/joint_array.h"

namespace tripose {

struct MotionClip {
  std::string name;          // file stem, e.g. "01_01"
  double fps = 0;            // frames per second of poses3d_world
  JointArray poses3d_world;  // (F,17,3) metres, world Z up
  std::string source;        // what was read and how it was mapped (one line)
};

struct MotionLoadOptions {
  std::string asf_path;        // ASF for an .amc; empty: look beside the .amc
  std::string joint_map_path;  // user joint map (docs/mocap.md); empty: built-in by joint names
  int skip_frames = 0;         // frames dropped from the start (frames; 01_01_mb.bvh: 1, its added T-pose)
  int max_frames = 0;          // keep at most this many frames after skipping (0 = all)
  double npy_fps = 50.0;       // frames per second assumed for an .npy input (Hz)
  double amc_fps = 120.0;      // frames per second of an .amc (Hz; AMC files do not say; CMU is 120)
  void Check() const;
};

MotionClip LoadMotion(const std::string& path, const MotionLoadOptions& options = {});

// One H36M joint's recipe: the mean of source points (each a named source
// joint, "<joint>.end" for an end site, plus an offset in that joint's local
// frame in source units), or the mean of already-mapped H36M joints.
struct JointSourcePoint {
  std::string name;
  Eigen::Vector3d offset_local = Eigen::Vector3d::Zero();  // source units, joint frame
};
struct JointRecipe {
  std::vector<JointSourcePoint> points;  // mean of these, or
  std::vector<int> h36m;                 // mean of these H36M joints (derived)
};
struct JointMap {
  std::string name;                    // e.g. "cmu-bvh-motionbuilder"
  std::array<JointRecipe, 17> joints;  // H36M order
  double metres_per_unit = 1.0;        // source units -> metres
  char up_axis = 'Y';                  // 'Y' or 'Z' (source frame)
  double yaw_deg = 0;                  // then turned about world Z by this (tripose's own BVH: 90)
};

// The built-in maps (docs/mocap.md explains every derived joint).
JointMap CmuAsfJointMap(double metres_per_unit);
JointMap CmuBvhMotionBuilderJointMap();
JointMap CmuBvh3dsMaxJointMap();
JointMap ICloneCcJointMap();
// Bandai Namco Research Motion dataset (UpperLeg_L, LowerArm_R, ...; cm, Y up).
JointMap BandaiNamcoJointMap();
// A BVH with the H36M joint names, as `tripose export --format bvh` writes
// it (Y up; each joint's origin is the joint): every joint maps to itself.
// The unit is not in the file: metres_per_unit is the one that makes the
// mean thigh (hip-knee offset) 0.15-1 m: metres, centimetres or millimetres.
JointMap TriposeBvhJointMap(double mean_thigh_file_units);
// Parses a user joint map (JSON, docs/mocap.md); errors name the file.
JointMap ReadJointMap(const std::string& path);

// Source frame (Y or Z up) -> world Z up: (x,y,z) -> (x,-z,y) for 'Y'.
Eigen::Matrix3d WorldFromSource(char up_axis);

}  // namespace tripose
