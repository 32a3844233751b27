// `tripose export`: a 3D pose sequence (an (F,17,3) .npy in metres) to CSV,
// JSON, TRC (OpenSim, Pose2Sim) and BVH, and a CAMERAS.json to a
// Pose2Sim-compatible calibration TOML. The pose formats, their axis
// conventions and how each writes a missing joint are in io/export.h; the
// TOML writer is io/calibration_toml.h (same world frame as the rig: camera 0
// for `tripose calibrate`; [metadata] error = 0.0).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "tripose/core/filtering.h"
#include "tripose/io/export.h"

namespace tripose {

struct ExportOptions {
  std::string poses;  // (F,17,3) .npy in metres: TRIANG_DIR/<seq>/pose3d_world.npy, PRED_DIR/<seq>.npy, gt_world.npy
  std::vector<std::string> outs;  // output files; format from the extension: .csv .json .trc .bvh .toml
  std::string format;   // force one format for every output: csv | json | trc | c3d | bvh | toml ("": from the extension)
  std::string cameras;  // CAMERAS.json, for the .toml output
  std::string csv_layout = "long";   // long (one row per frame and joint) | wide (one row per frame)
  double fps = 0;                    // frames/s; 0: the fps of --capture, else 50
  std::string capture;               // optional capture directory whose fps is used
  UpAxis up = UpAxis::kZ;            // up axis of the poses (and of nothing else), io/export.h
  // Empty: the poses are H36M-17. A detector format (coco17, body25,
  // body25b, halpe26): they are that detector's (F,K,3) keypoints (a
  // triangulation's keypoints_full.npy), written to TRC/C3D/CSV with
  // Pose2Sim's marker names (io/keypoint_formats.h Pose2SimMarkerNames).
  std::string keypoints;
  std::string frame_label;           // JSON "frame" field (default: "input, <up> up")
  double bvh_units_per_metre = 100;  // BVH length unit: 100 = centimetres, 1 = metres
  bool progress = false;             // a progress bar on stderr, one step per output file
  // Gap filling and low-pass before writing (core/filtering.h; tripose
  // filter): off unless filter.cutoff_hz > 0 or filter.fill_gaps > 0.
  // filter.fps is ignored: the export's fps is used.
  PoseFilterOptions filter = [] {
    PoseFilterOptions f;
    f.cutoff_hz = 0;
    f.fill_gaps = 0;
    return f;
  }();
  void Check() const;
};

struct ExportResult {
  std::vector<std::pair<std::string, std::string>> written;  // (path, format)
  int64_t frames = 0;
  int64_t frames_with_missing = 0;  // frames where at least one joint is NaN (after any gap filling)
  bool filtered = false;            // gap filling / low-pass applied (options.filter)
  PoseFilterStats filter;
  double fps = 0;
  bool has_bvh = false;
  BvhExportSummary bvh;
  std::vector<std::string> notes;  // e.g. the world frame of a TOML
  std::vector<std::string> markers;  // --keypoints: the marker names written
  std::string BriefReport() const;
};

// The format of one output path: `forced` when non-empty, else from the
// extension. Throws for an unknown one.
std::string ExportFormatOf(const std::string& path, const std::string& forced);

ExportResult RunExportImpl(const ExportOptions& options);

}  // namespace tripose
