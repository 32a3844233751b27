// A gravity-aligned, floored world for a self-calibrated rig.
//
// Self-calibration gives the rig in camera 0's frame: the vertical, the floor
// and the heading are unknown. WorldFrame is the rigid transform from that
// frame to the world every output shares (cameras.json, the Pose2Sim TOML,
// triangulations, TRC, C3D, CSV, JSON, BVH, the viewer):
//   +Z up (against gravity), the floor is Z = 0,
//   +X the horizontal direction camera 0 looks in (its x axis when it looks
//      straight down), +Y = Z x X (right-handed),
//   origin on the floor below the median pelvis of the poses used.
// point_in_world = world_from_rig_R * point_in_rig + world_from_rig_t.
//
// The vertical comes from the people in the capture (triangulated with the
// rig), by one of:
//   static   a trial where the person stands still (Pose2Sim's static
//            trial): the mean direction of the shanks (ankle to knee) over
//            its frames. On the Pose2Sim demo 0.1 deg from the board's.
//   motion   any motion: one least squares on the vertical n combining
//            (a) the floor plane through the planted ankles (still, and not
//            above the other ankle): sum w (n.(p - mean))^2 / (2 cm)^2, which
//            decides the directions the feet travel along, and (b) per
//            frame the pelvis over the supporting foot (the two ankles
//            weighted by how still each is; a person in balance keeps the
//            body over the base of support): - sum w (n.v)^2 / (0.1 rad)^2,
//            which decides the rest. A warning always says it is estimated,
//            with the feet's spread; when they hardly travel (< 0.5 m) it
//            says it can be several degrees off.
//   up       given by hand, as a direction in camera 0's frame.
// The floor, with the detector's heel and toe keypoints (WorldPoses::feet):
// the lowest of them on each still foot (weighted median of the stiller
// half), so the feet's lowest keypoints stand at Z = 0. Those keypoints sit
// on the shoe, a few cm above the sole (Pose2Sim's own triangulation of its
// demo: big toes 2.7 to 3.3 cm above the board), so the true floor is about
// that much lower. Without them, the floor: the heights of the still ankles (weighted median of the
// stiller half) less the ankle keypoint's height above the floor, 0.12 of
// the median hip-to-ankle leg by default: the median over six CMU mocap
// takes (131_01, 131_02, 002_01, 005_02, 01_01, 09_12; 0.085 to 0.126) of
// the still ankle joint's height over the leg. Anatomy alone (the lateral
// malleolus at 0.039 of the standing height, Drillis and Contini) gives
// 0.079; shoes and where a detector puts the ankle raise it (the Pose2Sim
// demo's own BODY_25B triangulation: ankles 11.9 cm above the board, about
// 0.16 of its leg). The H36M-17 skeleton has no heel or toe, so the floor is
// only as good as that ratio, a few centimetres; ankle_height_m gives it.
#pragma once

#include <array>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "tripose/core/joint_array.h"
#include "tripose/core/json.h"
#include "tripose/geometry/camera.h"

namespace tripose {

enum class WorldFrameMode {
  kCamera0,  // no change: camera 0's frame (the self-calibration's own)
  kAuto,     // static when a sequence's name contains "static" (any case), else motion
  kStatic,
  kMotion,
  kUp,
};

struct WorldFrameOptions {
  WorldFrameMode mode = WorldFrameMode::kCamera0;
  // kStatic: the sequence (a trial; "<trial>.p<k>" people sequences of it
  // count too); empty: the first whose name contains "static".
  std::string static_sequence;
  Eigen::Vector3d up_in_rig = Eigen::Vector3d::UnitZ();  // kUp: the up direction in camera 0's frame
  // An ankle moving at still_speed_mps counts half as still as one at rest
  // (weight still / (speed + still)), metres per second.
  double still_speed_mps = 0.1;
  double fps = 30;  // frames per second of the poses (speeds)
  double ankle_height_ratio = 0.12;  // ankle above the floor / hip-to-ankle leg (see above)
  double ankle_height_m = 0;         // > 0: the ankle's height above the floor, metres (overrides the ratio)
  void Check() const;
};

// "camera0" | "auto" | "static" | "static:SEQUENCE" | "motion" | "up:X,Y,Z".
// Throws naming `where` on anything else.
WorldFrameOptions ParseWorldSpec(const std::string& spec, const std::string& where = "--world");
std::string WorldSpecHelp();  // one line for --help

struct WorldPoses {
  std::string name;    // the sequence
  JointArray pose3d;   // (F,17,3) metres in the rig's frame (camera 0), NaN where missing
  // Optional: the detector's foot keypoints (heels, big and small toes) as
  // (F,n,3) metres in the same frame, and the side of each (0 right, 1
  // left). When given, the floor is the lowest of them on each still foot.
  JointArray feet = JointArray(0);
  std::vector<int> feet_side;
};

struct WorldFrame {
  bool aligned = false;  // false: identity (camera 0's frame)
  Eigen::Matrix3d world_from_rig_R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d world_from_rig_t = Eigen::Vector3d::Zero();
  std::string method;  // camera0 | static | motion | up
  std::string source;  // what the vertical was measured on, in words
  int64_t frames_used = 0;        // frames that gave the vertical
  double vertical_spread_deg = std::numeric_limits<double>::quiet_NaN();  // median angle of the per-frame verticals to the result
  double ankle_height_m = std::numeric_limits<double>::quiet_NaN();       // ankle above the floor (assumed or given)
  double leg_length_m = std::numeric_limits<double>::quiet_NaN();         // median hip-to-ankle (thigh + shank)
  // motion: the planted feet's horizontal spread (standard deviations
  // along the floor's two principal directions), and the angle between the
  // pelvis-over-support vertical alone and the result.
  std::array<double, 2> feet_spread_m{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  double support_vs_result_deg = std::numeric_limits<double>::quiet_NaN();
  bool ankle_given = false;     // ankle_height_m was given, not a ratio of the leg
  bool floor_from_feet = false; // the floor came from heel/toe keypoints (ankle_height_m is then measured)
  int64_t floor_samples = 0;                                               // still ankles that gave the floor
  double floor_spread_m = std::numeric_limits<double>::quiet_NaN();       // MAD of their heights
  std::vector<std::string> warnings;  // what the estimate cannot vouch for

  // Point and camera transforms.
  Eigen::Vector3d ToWorld(const Eigen::Vector3d& point_in_rig) const {
    return world_from_rig_R * point_in_rig + world_from_rig_t;
  }
  std::string Describe() const;  // the cameras file's "world" line
  std::string BriefReport() const;
  Json ToJson() const;
};

// Estimates the world from the rig's poses. kCamera0 gives the identity.
// Throws when the chosen method finds nothing to measure (no static
// sequence, no frame with the legs).
WorldFrame EstimateWorldFrame(const std::vector<WorldPoses>& sequences, const std::vector<Camera>& rig,
                              const WorldFrameOptions& options);

// The cameras re-expressed in the world (cam_from_world = cam_from_rig *
// rig_from_world); intrinsics unchanged.
std::vector<Camera> CamerasInWorld(const std::vector<Camera>& rig, const WorldFrame& world);
// Poses re-expressed in the world (NaN stays NaN).
JointArray PosesInWorld(const JointArray& pose3d_rig, const WorldFrame& world);

}  // namespace tripose
