#include <filesystem>
#include <iostream>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/pipeline/render.h"

namespace tripose {
namespace {

int RunRender(int argc, char** argv) {
  CLI::App app{
      "Render 2D keypoints (over a video when given) and 3D skeletons side by side (a triangulation or "
      "prediction, its ground truth, the camera rig) to an MP4/AVI video and PNG stills, and/or write a "
      "self-contained HTML viewer (three.js inlined). Examples: "
      "tripose render --pose3d TRIANG/walk/pose3d_world.npy --up -y --cameras CAMERAS.json "
      "--gt3d CAPTURE/walk/gt_world.npy --gt-up z --out walk.mp4 --stills stills --html walk.html; "
      "tripose render --capture CAPTURE --seq trial --camera cam01 --video cam01.mp4 --out cam01.mp4",
      "render"};
  RenderOptions o;
  app.add_option("--pose3d", o.pose3d, "(F,17,3) .npy of 3D poses in metres (a triangulation or prediction)");
  app.add_option("--pose3d-label", o.pose3d_label, "title of its panel")->capture_default_str();
  app.add_option("--person", o.people,
                 "a further person's (F,17,3) .npy drawn in the --pose3d panel, same frame (repeatable), e.g. "
                 "TRIANG/walk/p1/pose3d_world.npy");
  app.add_flag("--main-only-2d", [&](int64_t) { o.people_2d = false; },
               "the 2D panel draws only the capture's main person (by default a capture with every person also "
               "shows the camera's other tracked people, in grey, with their track ids)");
  bool all_people = false;
  app.add_flag("--people", all_people,
               "draw every further person triangulated beside --pose3d (its folder's p1/, p2/, ... "
               "pose3d_world.npy; from a capture with every person)");
  std::string up = UpAxisName(o.up), gt_up;
  app.add_option("--up", up,
                 "up axis of --pose3d and --cameras: z (world), -y (a calibrated rig's world = camera 0, lifter "
                 "predictions), y, or auto (level from the person's mean Hip->Neck direction)")
      ->capture_default_str();
  app.add_option("--gt3d", o.gt3d, "(F,17,3) .npy ground truth drawn beside (e.g. CAPTURE/<seq>/gt_world.npy)");
  app.add_option("--gt3d-label", o.gt3d_label, "title of its panel")->capture_default_str();
  app.add_option("--gt-up", gt_up, "up axis of --gt3d (default: --up)");
  app.add_option("--cameras", o.cameras, "CAMERAS.json: draw the rig's frustums with --pose3d");
  app.add_option("--capture", o.capture, "capture directory: draw the 2D keypoints of one camera");
  app.add_option("--seq", o.seq, "sequence of --capture (default: the first)");
  app.add_option("--camera", o.camera, "camera of --capture (default: the first)");
  app.add_option("--kp2d", o.kp2d, "or an (F,17,3) 2D keypoint .npy (x px, y px, confidence)");
  app.add_option("--video", o.video, "video whose frames go under the 2D keypoints (frame i = keypoint frame i)");
  app.add_option("--min-confidence", o.min_confidence, "2D joints below this confidence are not drawn")
      ->capture_default_str();
  app.add_option("--out,-o", o.out, "video file: .mp4 (mp4v; falls back to MJPG .avi) or .avi (MJPG)");
  app.add_option("--stills", o.stills_dir, "write PNG stills (frame_<n>.png) into this directory");
  app.add_option("--still-frames", o.still_frames, "frames for the stills (default: first, middle, last)")
      ->delimiter(',');
  app.add_option("--html", o.html, "write a self-contained HTML viewer of the 3D sequences here");
  app.add_option("--title", o.html_title, "title of the HTML viewer")->capture_default_str();
  app.add_option("--fps", o.fps,
                 "frames per second (0: the capture's, else the video's, else that of the capture the --pose3d "
                 "triangulation names, else 50)")
      ->capture_default_str();
  app.add_option("--height", o.panel_height,
                 "panel height in pixels (0: the 2D panel's image height, at most 1080; 480 without a 2D panel)")
      ->capture_default_str();
  app.add_option("--max-frames", o.max_frames, "render at most this many frames (0: all)")->capture_default_str();
  app.add_option("--stride", o.stride, "render every n-th frame")->capture_default_str();
  app.add_option("--azimuth", o.azimuth_deg, "view azimuth about the up axis, degrees")->capture_default_str();
  app.add_option("--elevation", o.elevation_deg, "view elevation, degrees")->capture_default_str();
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress bar on stderr");
  return RunCommand(app, argc, argv, [&] {
    o.progress = !quiet;
    o.up = ParseUpAxis(up, "render: --up");
    if (!gt_up.empty()) o.gt_up = ParseUpAxis(gt_up, "render: --gt-up");
    if (all_people) {
      TRIPOSE_CHECK(!o.pose3d.empty(), "render --people: needs --pose3d TRIANG/<seq>/pose3d_world.npy");
      const std::string dir = std::filesystem::path(o.pose3d).parent_path().string();
      int found = 0;
      for (int k = 1;; ++k) {
        const std::string p = JoinPath(JoinPath(dir, "p" + std::to_string(k)), "pose3d_world.npy");
        if (!PathExists(p)) break;
        o.people.push_back(p);
        ++found;
      }
      TRIPOSE_CHECK(found > 0, "render --people: no " << JoinPath(dir, "p1/pose3d_world.npy")
                                                       << " (the triangulation has one person; a capture with every "
                                                          "person is imported without --main-only)");
    }
    RenderResult r = RunRenderImpl(o);
    const std::string first =
        !o.out.empty() ? r.video_path : (!o.html.empty() ? o.html : JoinPath(o.stills_dir, "render"));
    WriteFileAtomic(first + ".config.toml", ResolvedConfig(app));
    std::cout << r.BriefReport();
  });
}

}  // namespace

int RunRenderCommand(int argc, char** argv) { return RunRender(argc, argv); }

}  // namespace tripose
