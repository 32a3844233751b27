// The static HTML viewer of `tripose render --html`: ONE self-contained file
// that plays 3D pose sequences with three.js (inlined from the copy vendored
// at build time, see cmake/vendor_three.cmake; nothing is fetched when the
// page opens). The pose data is embedded as JSON. Controls: play/pause
// (button or space), a frame slider, orbit with the mouse (drag: rotate,
// wheel: zoom, shift/right drag: pan).
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "tripose/core/joint_array.h"
#include "tripose/io/cameras_file.h"

namespace tripose {

// A rig drawn as frustums: line segments (x1,y1,z1,x2,y2,z2) in a display frame.
struct CameraGlyph {
  std::string name;
  Eigen::Vector3d center;  // display frame
  std::vector<std::array<double, 6>> lines;
};

// Frustum of every camera: the centre joined to the four image corners at
// `depth_m` in front of it, and those corners joined. `display_from_world`
// turns the rig's world (e.g. ZUpFromInput(-y) for a camera-0 world) into
// the display frame.
std::vector<CameraGlyph> RigGlyphs(const RigFile& rig, const Eigen::Matrix3d& display_from_world, double depth_m);

struct ViewerSequence {
  std::string label;
  JointArray pose3d;  // (F,17,3) metres, display frame (Z up), NaN = missing
};

struct ViewerInput {
  std::string title = "TriPose viewer";
  double fps = 50;                               // playback frames/s
  std::vector<ViewerSequence> sequences;         // drawn side by side, each on its own floor patch
  std::vector<CameraGlyph> cameras;              // in the frame of sequences[0]
  double azimuth_deg = -60, elevation_deg = 20;  // initial view
  bool autoplay = true;                          // start playing when opened
};

// The HTML text. Throws when three.js was not vendored at build time (the
// message says how to vendor it) or when there is nothing to show.
std::string BuildViewerHtml(const ViewerInput& input);

// True when the build embedded three.js.
bool ViewerAvailable();

}  // namespace tripose
