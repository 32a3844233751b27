#include <iostream>

#include "tripose/core/fs.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/pipeline/export.h"

namespace tripose {
namespace {

int RunExport(int argc, char** argv) {
  CLI::App app{
      "Export a 3D pose sequence ((F,17,3) .npy, metres) to CSV, JSON, TRC (OpenSim/Pose2Sim, Y up), C3D (mm, Z up) or BVH, "
      "and a CAMERAS.json to a Pose2Sim calibration TOML. The format follows each --out extension. "
      "Examples: tripose export TRIANG/walk/pose3d_world.npy --up -y --fps 50 --out walk.trc --out walk.bvh; "
      "tripose export --cameras CAMERAS.json --out Calib.toml",
      "export"};
  ExportOptions o;
  app.add_option("poses", o.poses, "(F,17,3) .npy of 3D poses in metres (NaN = missing)");
  app.add_option("--out,-o", o.outs, "output file, repeatable: .csv .json .trc .c3d .bvh .toml")->required();
  app.add_option("--format", o.format, "force one format for every output (csv|json|trc|c3d|bvh|toml)");
  app.add_option("--cameras", o.cameras, "CAMERAS.json for a .toml output");
  app.add_option("--csv-layout", o.csv_layout, "CSV layout: long (frame,joint rows) or wide (one row per frame)")
      ->capture_default_str();
  app.add_option("--fps", o.fps, "frames per second (0: the fps of --capture, else 50)")->capture_default_str();
  app.add_option("--capture", o.capture, "capture directory to take the fps from");
  std::string up = UpAxisName(o.up);
  app.add_option("--up", up,
                 "up axis of the poses: z (world, synth, ground truth, a rig calibrated with --world), -y (camera "
                 "frame: a rig calibrated with --world camera0, lifter predictions), y, or auto (level from the "
                 "person's mean Hip->Neck direction)")
      ->capture_default_str();
  app.add_option("--keypoints", o.keypoints,
                 "the poses are a detector's keypoints in its own layout (a triangulation's keypoints_full.npy): "
                 "coco17, body25, body25b or halpe26; written to .trc/.c3d/.csv with Pose2Sim's marker names "
                 "(heels, toes, eyes...: every marker of Pose2Sim's OpenSim setups)");
  app.add_option("--frame-label", o.frame_label, "the JSON 'frame' field (default: 'input, <up> up')");
  app.add_option("--bvh-units-per-metre", o.bvh_units_per_metre, "BVH length unit per metre (100: centimetres)")
      ->capture_default_str();
  std::string interpolation = GapInterpolationName(o.filter.interpolation);
  app.add_option("--filter-cutoff", o.filter.cutoff_hz,
                 "low-pass the poses before writing: zero-lag Butterworth cutoff in Hz, below fps/2 (0: off; see "
                 "tripose filter)")
      ->capture_default_str();
  app.add_option("--filter-order", o.filter.order, "Butterworth order for --filter-cutoff, 1-8")->capture_default_str();
  app.add_option("--fill-gaps", o.filter.fill_gaps,
                 "fill gaps of at most this many frames per joint before writing (0: off; missing joints are then "
                 "empty TRC cells / NaN)")
      ->capture_default_str();
  app.add_option("--interpolation", interpolation, "how --fill-gaps fills: linear, or cubic (a natural cubic spline through the filtered samples)")->capture_default_str();
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress bar on stderr");
  return RunCommand(app, argc, argv, [&] {
    o.progress = !quiet;
    o.up = ParseUpAxis(up, "export: --up");
    o.filter.interpolation = ParseGapInterpolation(interpolation, "export: --interpolation");
    ExportResult r = RunExportImpl(o);
    WriteFileAtomic(o.outs.front() + ".config.toml", ResolvedConfig(app));
    std::cout << r.BriefReport();
  });
}

}  // namespace

int RunExportCommand(int argc, char** argv) { return RunExport(argc, argv); }

}  // namespace tripose
