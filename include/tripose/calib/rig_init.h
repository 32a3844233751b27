// One rig from the pairwise poses, world = camera 0.
//
// Rotations: a maximum spanning tree of the pair graph weighted by inlier
// count, rooted at camera 0, chains the relative rotations; then chordal L2
// rotation averaging (each camera in turn becomes the projection to SO(3) of
// the inlier-weighted sum of R_ab R_a over its pairs) makes every pair count.
// Positions: camera 0 at the origin, the tree child of camera 0 with most
// inliers at t = t_0k (unit baseline, this fixes the gauge); the tracks both
// see are triangulated, and each further camera in tree order is placed by a
// robust linear resection with its rotation known (x ~ R X + t, 3 unknowns,
// Huber IRLS on the reprojection error); tracks are re-triangulated as
// cameras join. The scale is then unknown (unit baseline); scale.h fixes it.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "tripose/calib/observations.h"
#include "tripose/calib/pair_pose.h"
#include "tripose/geometry/camera.h"

namespace tripose {

// Rotations (cam_from_world, world = camera 0) from valid pairs. Returns false
// with `error` naming the cameras when the pair graph does not connect every
// camera. tree_parent[c] is c's parent in the spanning tree (-1 for camera 0).
bool AverageRotations(int num_cameras, const std::vector<PairPoseResult>& pairs, int iterations,
                      std::vector<Eigen::Matrix3d>* cam_from_world_R, std::vector<int>* tree_parent,
                      std::string* error);

// Least-squares camera centres from metric relative translations, with the
// rotations known: C_a - C_b = R_b^T t_ab for every pair (x_b = R_ab x_a + t_ab),
// C_0 = 0. `weights` per pair. Returns cam_from_world_t.
std::vector<Eigen::Vector3d> PositionsFromRelativeTranslations(const std::vector<Eigen::Matrix3d>& cam_from_world_R,
                                                               const std::vector<int>& pair_a,
                                                               const std::vector<int>& pair_b,
                                                               const std::vector<Eigen::Vector3d>& t_ab,
                                                               const std::vector<double>& weights);

struct RigInitOptions {
  int rotation_averaging_iterations = 20;  // chordal L2 sweeps
  double min_confidence = 0.3;             // observations used for triangulation / resection
  double resection_huber_px = 5.0;         // Huber scale of the resection IRLS, px
  int threads = 1;                         // the keypoint triangulations (the same result for any count)
  void Check() const;
};

struct RigInitResult {
  std::vector<Camera> cameras;              // intrinsics + cam_from_world (unit-baseline scale)
  std::vector<int> tree_parent;             // spanning tree over the pair graph
  int gauge_camera = -1;                    // camera whose |t| = 1 fixes the scale
  std::vector<double> resection_median_px;  // per camera (0 for the first two)
};

// False, with the reason in *failure, when the data cannot give a rig (a
// camera not connected, too few shared points for a resection); throws Error
// only on bad arguments (fewer than 2 cameras, mismatched sizes).
bool TryInitializeRig(const std::vector<Camera>& intrinsics, const std::vector<PairPoseResult>& pairs,
                      const std::vector<NormalizedSequence>& sequences,
                      const std::vector<std::vector<int64_t>>& frames_by_sequence, const RigInitOptions& options,
                      RigInitResult* out, std::string* failure);
// The same, throwing Error with the reason when the rig cannot be built.
RigInitResult InitializeRig(const std::vector<Camera>& intrinsics, const std::vector<PairPoseResult>& pairs,
                            const std::vector<NormalizedSequence>& sequences,
                            const std::vector<std::vector<int64_t>>& frames_by_sequence, const RigInitOptions& options);

}  // namespace tripose
