#include "tripose/core/fs.h"
#include "tripose/pipeline/calibrate.h"
#include "tripose/cli/calibration_flags.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"

namespace tripose {
namespace {

int RunCalibrate(int argc, char** argv) {
  CLI::App app{
      "Self-calibrate a static camera rig from the capture's 2D keypoints, confidences and intrinsics "
      "(never its ground truth). Writes a tripose-cameras file: world = camera 0, R cam_from_world, t in "
      "metres (scale from a bone-length prior), and a summary (reprojection px median/p90, inliers and "
      "rotation per pair, bundle adjustment, timing).",
      "calibrate"};
  CalibrateOptions o;
  CalibrationFlags f;
  bool quiet = false;
  app.add_option("CAPTURE", o.capture_dir, "capture directory (capture.json)")->required();
  app.add_option("--out", o.out_path, "CAMERAS.json to write")->required();
  AddCalibrationFlags(app, &f, &o.calib);
  AddPeopleFlags(app, &o.people);
  app.add_option("--sync", o.sync,
                 "time offsets between the cameras: auto (estimated from the keypoints, whole frames over "
                 "--sync-max-s, then sub-frame; written to CAMERAS.json), none (the cameras are in sync), or a "
                 "JSON file {\"camera\": frames, ...} or a cameras file; camera c's frame f + offset shows camera "
                 "0's frame f")
      ->capture_default_str();
  app.add_option("--world", o.world, "the world of CAMERAS.json: " + WorldSpecHelp())->capture_default_str();
  app.add_option("--ankle-height", o.ankle_height_m,
                 "with --world: the ankle keypoint's height above the floor in metres (0: 0.12 of the measured "
                 "hip-to-ankle leg, the median of CMU mocap takes)")
      ->capture_default_str();
  app.add_flag("--quiet", quiet, "no progress lines on stderr (warnings are still printed)");
  app.add_flag("--strict", o.strict,
               "exit non-zero when the calibration has warnings (too little motion, a camera that disagrees with "
               "the others, a scale from the prior...); the cameras file is still written");
  return RunCommand(app, argc, argv, [&] {
    ResolveCalibrationFlags(f, &o.calib);
    o.progress = !quiet;
    RunCalibrateImpl(o);
    if (!o.out_path.empty()) WriteFileAtomic(o.out_path + ".config.toml", ResolvedConfig(app));
  });
}

}  // namespace

int RunCalibrateCommand(int argc, char** argv) { return RunCalibrate(argc, argv); }

}  // namespace tripose
