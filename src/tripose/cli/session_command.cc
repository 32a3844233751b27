#include <iostream>

#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/calib/world_frame.h"
#include "tripose/pipeline/session.h"

namespace tripose {
namespace {

int RunSession(int argc, char** argv) {
  CLI::App app{
      "Run a Pose2Sim-like project folder from the detections to a TRC and C3D per trial and person: import every "
      "trial (a folder with pose/<camera>_json OpenPose folders), calibrate once from all trials pooled, "
      "triangulate, filter and export; a summary table at the end (and OUT/session.json). Resumable: a step runs "
      "only when its output is missing or older than its input. Example: tripose session "
      "../shared/data/pose2sim/S00_Demo_Session --out session_out",
      "session"};
  SessionOptions o;
  o.filter.cutoff_hz = 6;
  o.filter.fill_gaps = 10;
  std::string interpolation = GapInterpolationName(o.filter.interpolation);
  app.add_option("dir", o.dir, "the project folder (trials below it, a calibration folder with Calib*.toml)")
      ->required();
  app.add_option("--out,-o", o.out, "output folder: capture/, cameras.json, triangulation/, <trial>/, session.json")
      ->required();
  app.add_option("--calib", o.calib,
                 "calibration TOML (Pose2Sim/anipose) for the intrinsics and image sizes (default: the first "
                 "Calib*.toml in a folder of DIR whose name contains 'calib'); its extrinsics are only compared")
      ;
  app.add_option("--pose-folder", o.pose_folder, "the folder of each trial holding the <camera>_json folders")
      ->capture_default_str();
  app.add_option("--fps", o.fps, "frames per second (0: Pose2Sim's Config.toml frame_rate, else 30)")
      ->capture_default_str();
  app.add_option("--filter-cutoff", o.filter.cutoff_hz,
                 "zero-lag Butterworth cutoff in Hz before the export (0: no low-pass; see tripose filter)")
      ->capture_default_str();
  app.add_option("--filter-order", o.filter.order, "Butterworth order, 1-8")->capture_default_str();
  app.add_option("--fill-gaps", o.filter.fill_gaps, "fill gaps of at most this many frames per joint (0: none)")
      ->capture_default_str();
  app.add_option("--interpolation", interpolation, "how gaps are filled: linear or cubic")->capture_default_str();
  app.add_option("--world", o.world,
                 "the world of cameras.json, the triangulations and every export: " + WorldSpecHelp())
      ->capture_default_str();
  app.add_option("--ankle-height", o.ankle_height_m,
                 "with --world: the ankle keypoint's height above the floor in metres (0: 0.12 of the measured "
                 "hip-to-ankle leg, the median of CMU mocap takes)")
      ->capture_default_str();
  app.add_option("--detect-model", o.detect_model,
                 "trials with videos/ and no detections: the MoveNet model `tripose detect` runs on them (lightning, "
                 "thunder, multipose)")
      ->capture_default_str()
      ->check(CLI::IsMember({"lightning", "thunder", "multipose"}));
  app.add_option("--threads", o.threads, "CPU threads for calibration and triangulation")->capture_default_str();
  app.add_flag("--force", o.force, "redo every step, even those whose outputs are up to date");
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress on stderr");
  return RunCommand(app, argc, argv, [&] {
    o.progress = !quiet;
    o.filter.interpolation = ParseGapInterpolation(interpolation, "session: --interpolation");
    const SessionResult r = RunSessionImpl(o);
    std::cout << r.table << "steps run: " << r.steps_run.size() << ", up to date: " << r.steps_skipped.size()
              << "; summary: " << o.out << "/session.json\n";
  });
}

}  // namespace

int RunSessionCommand(int argc, char** argv) { return RunSession(argc, argv); }

}  // namespace tripose
