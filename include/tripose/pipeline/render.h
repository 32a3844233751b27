// `tripose render`: pictures of a capture and of 3D pose sequences.
//
// Writes, from the same inputs:
// - a video (--out .mp4 with H.264 'avc1', else 'mp4v', or .avi with MJPG; when
//   an .mp4 cannot be opened the video falls back to MJPG in .avi beside it);
// - PNG stills of chosen frames (--stills DIR);
// - one self-contained HTML viewer (--html FILE) that plays the 3D sequences
//   with three.js, which is vendored at build time (scripts/vendor_web.sh,
//   cmake/vendor_three.cmake) and inlined into the file: nothing is fetched
//   when the page is opened.
//
// Each video frame is a row of panels of the same height:
//   [2D]   the 2D keypoints of one camera of a capture (or an (F,17,3)
//          keypoint .npy), drawn over the frames of --video when given, else
//          on a blank canvas of the camera's image size;
//   [3D]   the main 3D sequence (--pose3d: a triangulation, a prediction),
//          with the camera rig (frustums) when --cameras is given;
//   [GT]   the ground truth (--gt3d) beside it.
// 3D panels are a small software renderer: a perspective view from a fixed
// azimuth/elevation of a Z-up display frame, a floor grid, bones drawn far to
// near with cv::line. Each 3D input states its up axis (see io/export.h):
// "z" for world poses (synth, ground truth), "-y" for camera frames (the rig
// of `tripose calibrate`, lifter predictions), "auto" to level from the person.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "tripose/io/export.h"

namespace tripose {

// Bone colours (B, G, R) of the skeleton drawings, shared with the tests.
constexpr std::array<uint8_t, 3> kRenderLeftBgr = {255, 140, 0};       // left limbs: blue
constexpr std::array<uint8_t, 3> kRenderRightBgr = {0, 70, 255};       // right limbs: red-orange
constexpr std::array<uint8_t, 3> kRenderCenterBgr = {60, 200, 60};     // spine and head: green
constexpr std::array<uint8_t, 3> kRenderGtBgr = {200, 200, 200};       // ground truth: light grey
constexpr std::array<uint8_t, 3> kRenderBackgroundBgr = {32, 32, 32};  // 3D panel background

struct RenderOptions {
  // 3D inputs
  std::string pose3d;               // (F,17,3) .npy in metres (TRIANG_DIR/<seq>/pose3d_world.npy, PRED_DIR/<seq>.npy)
  std::string pose3d_label = "3D";  // panel title
  // Further people drawn in the --pose3d panel (same frame and up axis):
  // (F,17,3) files such as TRIANG_DIR/<seq>/p1/pose3d_world.npy
  // (--people adds every p<k>/, k >= 1, beside --pose3d's folder).
  std::vector<std::string> people;
  UpAxis up = UpAxis::kZ;           // up axis of --pose3d and --cameras (io/export.h)
  std::string gt3d;                 // optional (F,17,3) .npy ground truth (e.g. CAPTURE/<seq>/gt_world.npy)
  std::string gt3d_label = "ground truth";
  std::optional<UpAxis> gt_up;  // up axis of --gt3d (none: the same as --up)
  std::string cameras;          // optional CAMERAS.json drawn with --pose3d (same frame)
  // 2D inputs
  std::string capture;           // capture directory for the 2D panel
  std::string seq;               // its sequence (empty: the first)
  std::string camera;            // its camera (empty: the first)
  std::string kp2d;              // or an (F,17,3) keypoint .npy (x px, y px, confidence)
  bool people_2d = true;         // --capture with every person (version 2): the camera's other tracks in grey
  std::string video;             // optional video whose frames go under the 2D keypoints
  double min_confidence = 0.05;  // a 2D joint below this confidence is not drawn
  // outputs
  std::string out;                    // video: .mp4 (H.264 'avc1', else 'mp4v') or .avi (MJPG); empty: none
  std::string stills_dir;             // PNG stills here (frame_<n>.png); empty: none
  std::vector<int64_t> still_frames;  // frames for the stills (empty: first, middle, last)
  std::string html;                   // self-contained HTML viewer; empty: none
  std::string html_title = "TriPose viewer";
  // frames and look
  double fps = 0;             // video frame rate; 0: the capture's, the video's, or that of the capture
                              // the --pose3d triangulation names, else 50
  int panel_height = 0;       // pixels; 0: the 2D panel's image height, at most 1080 (480 without a 2D panel)
  int64_t max_frames = 0;     // 0: every frame
  int stride = 1;             // render every stride-th frame
  double azimuth_deg = -60;   // view azimuth about the up axis, degrees
  double elevation_deg = 20;  // view elevation above the floor, degrees
  bool progress = true;       // a progress bar on stderr while the video is written
  void Check() const;
};

struct RenderResult {
  int64_t frames_in = 0;        // frames available in the inputs (the shortest)
  int64_t frames_rendered = 0;  // video frames written
  std::string video_path;       // the video as written (may be the .avi fallback), empty when none
  std::string video_codec;      // "avc1", "mp4v" or "MJPG"
  double fps = 0;               // the video's frame rate (before --stride)
  std::vector<std::string> still_paths;
  std::string html_path;
  int frame_width = 0, frame_height = 0;  // video frame size, pixels
  std::string BriefReport() const;
};

RenderResult RunRenderImpl(const RenderOptions& options);

// The vendored three.js (empty when it was not vendored at build time) and
// its version string; defined in the build-generated three_js.cc.
const char* VendoredThreeJs();
const char* VendoredThreeJsVersion();

}  // namespace tripose
