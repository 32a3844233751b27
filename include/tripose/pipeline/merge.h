// `tripose merge`: several captures, each with its own rig (and, when given,
// its own triangulation and calibrated cameras), made into one capture that
// `tripose train` learns from, so that one lifter learns from recordings of
// several sessions or rigs (and from the many virtual rigs of `tripose
// synth --rig random:N`).
//
// Part k (named by --names, default "p<k>") contributes its cameras as
// "<name>_<camera>" and its sequences as "<name>_<sequence>". A merged
// sequence holds keypoints only for its own part's cameras: every other
// camera does not see it (capture.json lists no file for it), so a sample's
// views, and so L_R, never mix two rigs. Written:
//   OUT/capture.json, OUT/<seq>/<camera>.npy    the keypoints, copied
//   OUT/capture.json ground_truth               only when every part has one
//                                               (evaluation and supervised
//                                               training; the weak modes never
//                                               select with it)
//   OUT/cameras.json                            every part's calibrated
//                                               cameras, renamed; each part
//                                               keeps its own world frame
//                                               (only R_v R_i^T within a
//                                               part is meaningful)
//   OUT/triangulation/<seq>/<camera>.pose3d_cam.npy (and .kp2d.npy),
//   OUT/triangulation/cameras.json, triangulation.json
//                                               when triangulations are given
//                                               (with each part's applied
//                                               time offsets, renamed)
// The per-camera files of a triangulation are in that camera's own frame, so
// they carry over unchanged; its world-frame files (pose3d_world.npy and the
// per-frame quality records) are not copied: the parts have no common world.
// Captures with every person (version 2) and full detector keypoints are
// refused / left out with a message. A capture may hold at most
// kMaxCaptureViewFrames frames x cameras, every camera counted for every
// sequence (io/capture.h): a merge beyond that is refused before anything is
// written.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tripose {

struct MergeOptions {
  std::vector<std::string> captures;        // CAPTURE of each part (>= 1)
  std::vector<std::string> triangulations;  // empty, or TRIANG_DIR of each part
  std::vector<std::string> cameras;         // empty, or CAMERAS.json of each part (default TRIANG_DIR/cameras.json)
  std::vector<std::string> names;           // empty, or one name per part: letters, digits, '-', '.'
  std::string out;                          // the merged capture's folder
  void Check() const;
};

// A triangulation is refused when the median distance between its poses,
// projected through the part's calibrated lenses, and the capture's 2D is
// above max(kMaxMergeReprojectionPx, kMaxMergeReprojectionShare x the image
// diagonal) for any (sequence, camera): it was made from another capture
// or with other cameras, however well its names and frame counts match.
constexpr double kMaxMergeReprojectionPx = 25.0;
constexpr double kMaxMergeReprojectionShare = 0.02;

struct MergeSummary {
  std::string out;
  int parts = 0;
  int cameras = 0;
  int sequences = 0;
  int64_t frames = 0;
  bool ground_truth = false;
  bool triangulation = false;
  bool rig = false;
  double worst_median_reprojection_px = 0;  // the largest per-(sequence, camera) median of that check
  std::vector<std::string> notes;  // what was left out, and why
  std::string BriefReport() const;
};

MergeSummary RunMergeImpl(const MergeOptions& options);

}  // namespace tripose
