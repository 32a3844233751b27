#include <cmath>
#include <cstdlib>
#include <string>

#include "tripose/core/distributed_env.h"
#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/cli/calibration_flags.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/pipeline/triangulate.h"

namespace tripose {
namespace {

int RunTriangulate(int argc, char** argv) {
  CLI::App app{
      "Triangulate every frame's 3D pose from the capture's 2D keypoints. With --cameras the rig is read; "
      "without, it is self-calibrated first (same flags as `tripose calibrate`, written to "
      "TRIANG_DIR/cameras.json). Writes TRIANG_DIR/triangulation.json and per sequence pose3d_world.npy "
      "(F,17,3 metres, NaN where missing), <camera>.pose3d_cam.npy, quality.npy (F,17 reprojection px) and "
      "views_used.npy (F,17).",
      "triangulate"};
  TriangulateOptions o;
  CalibrationFlags f;
  bool quiet = false, no_refine = false, no_view_ransac = false, no_camera_frames = false;
  app.add_option("CAPTURE", o.capture_dir, "capture directory (capture.json)")->required();
  app.add_option("--cameras", o.cameras_path, "CAMERAS.json (tripose-cameras); default: self-calibrate first");
  app.add_option("--out", o.out_dir, "TRIANG_DIR to write")->required();
  AddCalibrationFlags(app, &f, &o.calib);
  AddPeopleFlags(app, &o.people);
  app.add_option("--sync", o.sync,
                 "time offsets between the cameras: auto (with --cameras: the cameras file's offsets; without: "
                 "estimated from the keypoints), none (the cameras are in sync), or a JSON file {\"camera\": "
                 "frames, ...} or a cameras file; camera c's frame f + offset shows camera 0's frame f")
      ->capture_default_str();
  app.add_flag("--per-frame", o.per_frame,
               "moving cameras: estimate the cameras in every frame on its own (default method; each frame's world "
               "is its camera 0)");
  app.add_option("--tri-min-confidence", o.triangulation.min_confidence,
                 "keypoints below this confidence are not triangulated")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--min-views", o.triangulation.triangulation.min_views, "views a joint needs to be triangulated")
      ->check(CLI::Range(2, 32))
      ->capture_default_str();
  std::string view_outlier = "auto";
  app.add_option("--view-outlier-px", view_outlier,
                 "RANSAC over views: a view further than this from the consensus point is rejected. auto: "
                 "--view-outlier-sigmas x the keypoint noise measured with the rig, at least 15 px; or a fixed "
                 "number of pixels")
      ->capture_default_str();
  app.add_option("--fill-gaps", o.triangulation.fill_gap_frames,
                 "a joint missing for at most this many frames between two triangulated ones is interpolated "
                 "linearly (quality NaN, 0 views: not triangulated; counted as joints_interpolated); 0: no filling")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  app.add_option("--view-outlier-sigmas", o.triangulation.view_outlier_sigmas,
                 "--view-outlier-px auto: the threshold in noise sigmas")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--tri-min-angle", o.triangulation.triangulation.min_angle_deg,
                 "a joint is triangulated only when two of its rays meet at this angle or more, degrees (below it "
                 "the depth is not determined, e.g. the same camera twice); 0: no check")
      ->check(CLI::Range(0.0, 89.0))
      ->capture_default_str();
  app.add_flag("--no-refine", no_refine, "weighted DLT only, no Gauss-Newton refinement");
  app.add_flag("--no-view-ransac", no_view_ransac, "use every view, no RANSAC over views");
  app.add_flag("--no-camera-frames", no_camera_frames, "do not write <camera>.pose3d_cam.npy");
  app.add_flag("--quiet", quiet, "no progress on stderr (warnings are still printed)");
  app.add_flag("--strict", o.strict,
               "exit non-zero when there are warnings (a camera whose keypoints are rejected far more than the "
               "others', few complete frames, and the calibration's own when it runs here); outputs are still "
               "written");
  std::string shard;
  app.add_option("--shard", shard,
                 "i/N: triangulate only shard i of N of the sequences (balanced by frames; needs --cameras); "
                 "'env': i/N from RANK/WORLD_SIZE. The last shard to finish merges triangulation.json");
  return RunCommand(app, argc, argv, [&] {
    ResolveCalibrationFlags(f, &o.calib);
    o.triangulation.threads = o.calib.threads;
    if (view_outlier != "auto") {
      char* end = nullptr;
      const double px = std::strtod(view_outlier.c_str(), &end);
      TRIPOSE_CHECK(
          !view_outlier.empty() && end == view_outlier.c_str() + view_outlier.size() && std::isfinite(px) && px > 0,
          "triangulate --view-outlier-px: expected auto or a positive number of pixels, got '" << view_outlier << "'");
      o.triangulation.auto_view_outlier = false;
      o.triangulation.triangulation.view_outlier_px = px;
    }
    o.triangulation.triangulation.refine = !no_refine;
    o.triangulation.triangulation.ransac_over_views = !no_view_ransac;
    o.write_camera_frames = !no_camera_frames;
    o.progress = !quiet;
    if (shard == "env") {
      const DistributedEnv env = DistributedEnv::FromEnvironment();
      TRIPOSE_CHECK(env.from_environment, "triangulate --shard env: RANK and WORLD_SIZE are not set");
      o.shard_index = env.rank;
      o.shard_count = env.world_size;
    } else if (!shard.empty()) {
      ParseShard(shard, &o.shard_index, &o.shard_count, "triangulate --shard");
    }
    o.config_toml = ResolvedConfig(app);
    RunTriangulateImpl(o);
  });
}

}  // namespace

int RunTriangulateCommand(int argc, char** argv) { return RunTriangulate(argc, argv); }

}  // namespace tripose
