// Acclaim ASF (skeleton) and AMC (motion) files, as used by the CMU motion
// capture database: parsers and forward kinematics.
//
// ASF: ":units" (length L: one file unit is 0.0254 / L metres, so the CMU
// "length 0.45" gives 0.056444 m; "angle deg|rad"), ":root" (order of the
// root's AMC values, e.g. "TX TY TZ RX RY RZ"; "axis" order; position and
// orientation), ":bonedata" (per bone: id, name, unit direction and length
// in the world frame of the rest pose, "axis ax ay az ORDER" giving the
// bone's local frame C, dof list, limits) and ":hierarchy" (parent child...).
// AMC: header lines (":FULLY-SPECIFIED", ":DEGREES" / ":RADIANS"), then per
// frame its number alone on a line and one line "bone v1 v2 ..." per bone with
// dofs, values in the order of that bone's dof list.
//
// Forward kinematics (all rotations compose "first listed acts first": axis
// "XYZ" or dofs "rx ry rz" give Rz * Ry * Rx):
//   C_b = Euler(axis_b),  M_b = Euler(AMC values of b in dof order)
//   W_root = C_root * M_root * C_root^-1,  root position = position + (TX,TY,TZ)
//   W_b = W_parent * C_b * M_b * C_b^-1
//   start_b = end_parent (the root position for the root's children)
//   end_b = start_b + length_b * W_b * direction_b
// The bone's frame (local -> file frame) is W_b * C_b. Results are in file
// units and the file's frame (Y up for CMU); io/motion.h converts.
//
// Translation and length dofs (tx ty tz l) on bones are rejected with an
// error: the CMU files never use them. Parse errors throw
// tripose::Error("<file>:<line>: <what>").
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace tripose {

enum class AsfDof { kTx, kTy, kTz, kRx, kRy, kRz, kL };

struct AsfBone {
  int id = 0;
  std::string name;
  Eigen::Vector3d direction = Eigen::Vector3d::UnitY();  // unit, file frame at rest
  double length = 0;                                     // file units
  Eigen::Vector3d axis_deg = Eigen::Vector3d::Zero();    // angles of C, degrees
  std::string axis_order = "XYZ";
  std::vector<AsfDof> dofs;
  std::vector<std::pair<double, double>> limits;  // one per dof when given (file angle units)
  int parent = -1;                                // bone index; -1 means the root
};

struct AsfSkeleton {
  std::string source;  // file name, for messages
  std::string name;
  double length_multiplier = 1.0;   // ":units length L"
  double metres_per_unit = 0.0254;  // 0.0254 / L
  bool degrees = true;              // ":units angle deg"
  std::vector<AsfDof> root_order;   // the root's AMC values
  std::string root_axis_order = "XYZ";
  Eigen::Vector3d root_position = Eigen::Vector3d::Zero();         // file units
  Eigen::Vector3d root_orientation_deg = Eigen::Vector3d::Zero();  // degrees
  std::vector<AsfBone> bones;                                      // sorted so that parents come before children

  int BoneIndex(const std::string& name) const;  // -1 when absent
};

struct AmcMotion {
  std::string source;
  bool degrees = true;
  int64_t frames = 0;
  std::vector<double> root_values;               // frames * root_order.size()
  std::vector<std::vector<double>> bone_values;  // [bone] frames * dofs.size()
};

AsfSkeleton ParseAsf(const std::string& text, const std::string& name);
AsfSkeleton ReadAsf(const std::string& path);
AmcMotion ParseAmc(const std::string& text, const std::string& name, const AsfSkeleton& skeleton);
AmcMotion ReadAmc(const std::string& path, const AsfSkeleton& skeleton);

struct AsfPose {
  Eigen::Vector3d root = Eigen::Vector3d::Zero();  // file units
  std::vector<Eigen::Vector3d> bone_start, bone_end;
  std::vector<Eigen::Matrix3d> bone_frame;  // W_b * C_b: bone local -> file frame
};

void AsfForwardKinematics(const AsfSkeleton& skeleton, const AmcMotion& motion, int64_t f, AsfPose* pose);

}  // namespace tripose
