// Exports of 3D pose sequences and rigs in formats that other tools read:
// CSV, JSON, TRC (OpenSim / Pose2Sim) and BVH. (The cameras as a
// Pose2Sim-compatible calibration TOML: io/calibration_toml.h.)
//
// Input poses are a JointArray (F,17,3) in metres, H36M-17 order
// (core/skeleton.h); a missing joint is (NaN, NaN, NaN). Every format says
// how it writes a missing joint:
//   CSV   empty cells;               JSON  null instead of [x,y,z];
//   TRC   empty X/Y/Z cells (OpenSim's TRCFileAdapter reads an empty cell as
//         a missing marker, NaN);
//   BVH   has no missing-value marker: a joint rotation that cannot be solved
//         in a frame keeps its value of the previous frame (the first solved
//         value for leading frames); BvhExportSummary counts the filled values.
//
// Axes. Our world poses (capture ground truth, synth) are Z up, and so is
// the gravity world of `tripose calibrate --world ...` / `tripose session`
// (calib/world_frame.h). The rig's world from `tripose calibrate --world
// camera0` (the default) is camera 0 (x right, y down, z forward), and lifter
// predictions are in a camera frame: both are "-y up". CSV and
// JSON keep the input frame. TRC and BVH are written Y up (OpenSim, Pose2Sim
// and BVH convention) with YUpFromInput():
//   up "z"  : (X,Y,Z) = (y, z, x)   Pose2Sim's zup2yup (X->Y, Y->Z, Z->X);
//   up "-y" : (X,Y,Z) = (x, -y, -z) a half turn about x (camera frame);
//   up "y"  : unchanged.
//   up "auto": estimated from the poses (LevelingZUp), then as "z".
// All are proper rotations (det +1), so handedness is kept. A camera-0 world
// is only as level as camera 0: "auto" levels it from the person's posture
// (tens of degrees off for one who leans; --world measures the vertical).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "tripose/core/joint_array.h"
#include "tripose/core/json.h"

namespace tripose {

// ---------------------------------------------------------------- axes
enum class UpAxis { kZ, kY, kNegY, kAuto };

// "z", "y", "-y" or "auto"; anything else throws naming `where`.
UpAxis ParseUpAxis(const std::string& s, const std::string& where);
std::string UpAxisName(UpAxis up);
// Rotation from the input frame to a Y-up frame (see the table above).
// kAuto needs the poses: use YUpFromPoses.
Eigen::Matrix3d YUpFromInput(UpAxis up);
// Rotation from the input frame to a Z-up frame (renderers): "z" identity,
// "y" (x,y,z) -> (z,x,y) (inverse of zup2yup), "-y" (x,y,z) -> (x,z,-y).
// kAuto needs the poses: use ZUpFromPoses.
Eigen::Matrix3d ZUpFromInput(UpAxis up);
// The smallest rotation taking the person's mean "up" to +Z: the mean of the
// unit vectors Hip -> Neck (Hip -> Thorax where the neck is missing) over
// the frames. Assumes a mostly upright person (standing, walking); the error
// is the mean trunk lean. Throws when no frame has those joints.
Eigen::Matrix3d LevelingZUp(const JointArray& pose3d);
// As ZUpFromInput / YUpFromInput, with kAuto resolved from `pose3d`.
Eigen::Matrix3d ZUpFromPoses(UpAxis up, const JointArray& pose3d);
Eigen::Matrix3d YUpFromPoses(UpAxis up, const JointArray& pose3d);
// A copy of `pose3d` with every finite joint rotated by `R` (NaN stays NaN).
JointArray RotatePoses(const JointArray& pose3d, const Eigen::Matrix3d& R);

// ---------------------------------------------------------------- CSV / JSON
enum class CsvLayout {
  kLong,  // frame,time_s,joint,name,x_m,y_m,z_m: one row per frame and joint
  kWide,  // frame,time_s,Hip_x,Hip_y,Hip_z,...: one row per frame
};
// Frames are numbered from 0; time_s = frame / fps. Values in metres with 6
// decimals (micrometres), missing joints as empty cells.
// marker_names: as TrcOptions::marker_names (empty: H36M-17).
std::string PosesToCsv(const JointArray& pose3d, double fps, CsvLayout layout,
                       const std::vector<std::string>& marker_names = {});

// {"format":"tripose-poses3d","version":1,"skeleton":"h36m17","joints":[..],
//  "parents":[..],"units":"m","fps":..,"frame":<frame>,"frames":F,
//  "poses":[[[x,y,z] or null, x17], xF]}; values rounded to 1e-6 m.
Json PosesToJson(const JointArray& pose3d, double fps, const std::string& frame);

// ---------------------------------------------------------------- TRC
struct TrcOptions {
  double fps = 50;                      // frames/s: DataRate, CameraRate and OrigDataRate
  UpAxis input_up = UpAxis::kZ;         // up axis of the input poses; the file is Y up
  std::string file_name = "poses.trc";  // written on the PathFileType line
  int64_t orig_start_frame = 0;  // OrigDataStartFrame: index of the first frame in the source (Pose2Sim writes 0)
  // Empty: the poses are (F,17,3) H36M, named by H36mJointNames(); else one
  // name per joint of (F,J,3) poses (a detector's keypoints, e.g.
  // Pose2SimMarkerNames()), and input_up may not be auto.
  std::vector<std::string> marker_names;
  void Check() const;
};
// The TRC text (tab separated, '\n' line ends):
//   PathFileType 4 (X/Y/Z) <file_name>
//   DataRate CameraRate NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame OrigNumFrames
//   <fps> <fps> <F> 17 m <fps> <orig_start_frame> <F>
//   Frame# Time <marker1> _ _ <marker2> _ _ ...      (marker names: H36mJointNames())
//   _ _ X1 Y1 Z1 X2 Y2 Z2 ...
//   1 0.000000 x y z ...                              (Frame# from 1, Time = (Frame#-1)/fps)
// Every field is followed by a tab, as OpenSim's own writer does: OpenSim's
// reader drops only the final empty token of a line, so a missing last
// marker (three empty cells) keeps the row length. Pose2Sim writes Time =
// Frame#/fps instead; both readers take the Time column as given.
std::string PosesToTrc(const JointArray& pose3d, const TrcOptions& options);

// ---------------------------------------------------------------- BVH
// C3D (io/c3d.h): the 17 joints as points labelled with the TRC's marker
// names, millimetres, Z up (the lab convention of C3D files; OpenSim's C3D
// reader and Mokka take it as it is), floating point, no analog data; a
// missing joint is an invalid point (residual -1).
struct C3dExportOptions {
  double fps = 50;
  UpAxis input_up = UpAxis::kZ;  // up axis of the input poses; the file is Z up
  std::vector<std::string> marker_names;  // as TrcOptions::marker_names
};
std::string PosesToC3d(const JointArray& pose3d, const C3dExportOptions& options);

struct BvhExportOptions {
  double fps = 50;                  // frames/s: "Frame Time: 1/fps"
  UpAxis input_up = UpAxis::kZ;     // up axis of the input poses; the BVH is Y up, facing +Z
  double units_per_metre = 100;     // BVH length unit: 100 writes centimetres, 1 metres
  double end_site_fraction = 0.25;  // End Site offset of a leaf joint, as a fraction of its own bone
  void Check() const;
};

struct BvhExportSummary {
  int64_t frames = 0;
  int64_t frames_complete = 0;        // frames where every joint is finite
  int64_t filled_values = 0;          // (frame, joint) rotations or root positions held from a neighbour frame
  std::vector<double> bone_length_m;  // one per bone, H36mBones() order, as written
  // Forward kinematics of the written channels against the input, over the
  // frames where the joint is finite, in metres (before the unit scale).
  std::array<double, kNumJoints> fk_error_rms_m{};
  std::array<double, kNumJoints> fk_error_max_m{};
  double fk_error_max_all_m = 0;
  std::string BriefReport() const;
};

struct BvhExport {
  std::string text;
  BvhExportSummary summary;
};

// Joint positions -> a BVH with fixed bone offsets and per-frame rotations.
//
// Hierarchy: the H36M tree, root Hip with channels "Xposition Yposition
// Zposition Zrotation Xrotation Yrotation", every other joint "Zrotation
// Xrotation Yrotation" (rotation matrix Rz*Rx*Ry, degrees). A joint's
// rotation turns the bones to its children; global G_j = G_parent * R_j and
// p_child = p_j + G_j * offset_child. Leaf joints (feet, wrists, head) carry
// zero rotations and an End Site along their bone.
//
// Rest pose (G = identity) is T-like in a Y-up frame facing +Z (+X is the
// person's left): legs along -Y, spine, neck and head along +Y, left arm +X,
// right arm -X. Bone offsets are fixed for the whole sequence:
// - a bone whose parent joint has one child (the limbs, spine->thorax,
//   neck->head): its T-pose direction times its median length over the
//   frames where both ends are finite;
// - the children of the two joints with several children, Hip (RHip, LHip,
//   Spine) and Thorax (Neck, LShoulder, RShoulder): the component-wise
//   median of the child's offset in the parent's body frame (below), so the
//   person's own hip and shoulder geometry is kept instead of a forced T.
//
// Rotations, per frame:
// - Hip and Thorax (several children, so the twist is observable): the
//   rotation that best aligns, in least squares (Kabsch), the children's
//   rest offsets with the vectors from the joint's BVH position to the
//   observed children (two non-parallel children suffice). The body frame
//   used for the offsets above has Y along the primary child (Hip->Spine,
//   Thorax->Neck), X along the left-minus-right child line (LHip-RHip,
//   LShoulder-RShoulder) orthogonalised against Y, and Z = X x Y; the rest
//   pose of the trunk is that frame aligned with the BVH axes.
// - every other joint with one child: the minimal (swing) rotation, in the
//   parent's frame, that takes the rest direction to the direction from the
//   joint's BVH position (forward kinematics of this frame so far) to the
//   observed child, R_j = Swing(d_rest, G_parent^T d). Twist about a bone is
//   not observable from positions; this choice adds none relative to the
//   parent. Aiming from the FK position (rather than from the observed
//   parent) keeps errors from piling up along a chain: each child is off
//   its observation only by its own bone-length residual.
// Joint positions are therefore reproduced exactly for a rigid skeleton;
// for noisy input see the summary's FK errors. Euler angles are unwrapped
// frame to frame.
// A bone with no frame where both ends are finite gets the H36M mean length
// (H36mMeanBoneLengths) in its T-pose direction. Throws when the root (Hip)
// is never finite.
BvhExport PosesToBvh(const JointArray& pose3d, const BvhExportOptions& options);

// ---------------------------------------------------------------- TOML
// The cameras as a Pose2Sim calibration TOML: io/calibration_toml.h
// (CalibrationTomlToString) writes it; `tripose export --out X.toml` uses it.

}  // namespace tripose
