#include <cstdio>
#include <iostream>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/split.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/pipeline/synth.h"

namespace tripose {

namespace {

void ParseSize(const std::string& s, int* w, int* h) {
  int a = 0, b = 0;
  char x = 0, extra = 0;
  const int got = std::sscanf(s.c_str(), "%d%c%d%c", &a, &x, &b, &extra);
  TRIPOSE_CHECK(got == 3 && (x == 'x' || x == 'X') && a > 0 && b > 0,
                "synth: --image-size must be WxH in pixels (e.g. 1000x1000), got '" << s << "'");
  *w = a;
  *h = b;
}

int RunSynth(int argc, char** argv) {
  CLI::App app{
      "Synthesize a capture with ground truth: 3D motion (BVH, ASF/AMC, an (F,17,3) .npy in metres Z up, "
      "or the built-in procedural motion) placed in a virtual rig (the Human3.6M rig of a subject, or N "
      "cameras on a ring), projected with distortion, with Gaussian pixel noise, outliers and "
      "occlusion-like dropouts. See docs/mocap.md and docs/synth.md.",
      "synth"};
  SynthOptions o;
  std::string builtin, image_size = "1000x1000";
  bool no_center = false;
  app.add_option("--motion", o.motions,
                 "motion file, repeatable (one sequence each, named from the file stem): .bvh, .amc (ASF beside "
                 "it or --asf), (F,17,3) .npy; or builtin:<action>");
  app.add_option("--builtin", builtin,
                 "comma-separated built-in procedural motions: walk, jog, jump, turn, squat, wave, freestyle (random "
                 "poses within anatomical ranges, one-leg stances), mixed");
  app.add_option("--builtin-seconds", o.builtin_seconds, "length of each built-in sequence (s)")->capture_default_str();
  app.add_option("--asf", o.load.asf_path, "ASF skeleton for .amc motions (default: <subject>.asf beside the .amc)");
  app.add_option("--joint-map", o.load.joint_map_path,
                 "JSON joint map from the mocap skeleton to H36M-17 (docs/mocap.md; default: built-in by joint names)");
  app.add_option("--skip-frames", o.load.skip_frames,
                 "frames dropped from the start of each motion file (01_01_mb.bvh has an added T-pose frame 0: 1)")
      ->capture_default_str();
  app.add_option("--npy-fps", o.load.npy_fps, "frame rate of .npy motions (Hz)")->capture_default_str();
  app.add_option("--amc-fps", o.load.amc_fps, "frame rate of .amc motions (Hz; CMU: 120)")->capture_default_str();
  app.add_option("--rig", o.rig,
                 "h36m:<subject> (S1, S5-S9, S11; S2-S4, S10), ring:<cameras>, or random:<cameras> (placed at "
                 "random: distances 2.5-7 m, heights 0.4-3.2 m, roll, image sizes and focal lengths of their own; "
                 "docs/synth.md)")
      ->capture_default_str();
  o.random.seed = 0;
  app.add_option("--rig-seed", o.random.seed, "random:<cameras>: the seed of the rig (0: --seed)")
      ->capture_default_str();
  app.add_option("--rig-roll-max", o.random.max_roll_deg,
                 "random:<cameras>: largest camera roll about the optical axis (deg)")
      ->capture_default_str();
  app.add_option("--ring-radius", o.ring.radius_m, "ring: horizontal distance of the cameras from the centre (m)")
      ->capture_default_str();
  app.add_option("--ring-height", o.ring.height_m, "ring: camera height above the floor (m)")->capture_default_str();
  app.add_option("--ring-target-height", o.ring.target_height_m,
                 "ring: height of the point the optical axes go through (m)")
      ->capture_default_str();
  app.add_option("--focal", o.ring.focal_px, "ring: focal length (px)")->capture_default_str();
  app.add_option("--focals", o.ring.focals_px,
                 "ring: one focal length per camera (px), comma-separated (default: --focal for all)")
      ->delimiter(',');
  app.add_option("--time-offsets", o.synth.time_offsets_frames,
                 "unsynchronised cameras: one offset per camera in frames, comma-separated (camera c's frame f shows "
                 "the instant of frame f - offset; fractions allowed); default: in sync")
      ->delimiter(',');
  app.add_flag("--no-distortion", o.no_distortion,
               "project without lens distortion (the Human3.6M rigs have some; ring rigs have none)");
  app.add_option("--image-size", image_size, "ring: image size WxH (px)")->capture_default_str();
  app.add_option("--noise-px", o.synth.noise_px, "Gaussian 2D noise sigma per coordinate (px)")->capture_default_str();
  app.add_option("--outliers", o.synth.outlier_fraction, "fraction of in-view observations made outliers")
      ->capture_default_str();
  app.add_option("--outlier-swap-share", o.synth.outlier_swap_share,
                 "share of outliers that are left/right swaps or large displacements (the rest: uniform in the image)")
      ->capture_default_str();
  app.add_option("--dropouts", o.synth.dropout_fraction,
                 "expected fraction of observations inside occlusion runs (low confidence or missing)")
      ->capture_default_str();
  app.add_option("--dropout-min-s", o.synth.dropout_min_s, "shortest occlusion run (s)")->capture_default_str();
  app.add_option("--dropout-max-s", o.synth.dropout_max_s, "longest occlusion run (s)")->capture_default_str();
  app.add_option("--dropout-missing-share", o.synth.dropout_missing_share,
                 "share of occlusion runs that are missing (NaN, NaN, 0) rather than low-confidence")
      ->capture_default_str();
  app.add_option("--fps", o.synth.fps, "output frame rate (Hz; the 3D is linearly interpolated; 0 keeps the motion's)")
      ->capture_default_str();
  app.add_option("--speed", o.synth.speed,
                 "playback speed of every motion, 0.1-10 (1.25: a quarter faster, fewer frames; for training lifters "
                 "on other tempi)")
      ->capture_default_str();
  app.add_option("--max-frames", o.synth.max_frames, "keep at most this many output frames per sequence (0 = all)")
      ->capture_default_str();
  app.add_option("--people", o.people,
                 "people per scene: the motions are taken this many at a time, one sequence each, with crossing "
                 "paths, occlusion and shuffled detection order (a capture with every person, version 2)")
      ->capture_default_str();
  app.add_option("--seed", o.synth.seed, "random seed (noise, outliers, dropouts, built-in subjects)")
      ->capture_default_str();
  app.add_flag("--no-center", no_center,
               "keep the motion where it is (default: move its mean pelvis under the rig's focus point)");
  app.add_option("--out", o.out, "capture directory to write")->required();
  return RunCommand(app, argc, argv, [&] {
    o.builtin = SplitComma(builtin);
    o.synth.center_in_rig = !no_center;
    ParseSize(image_size, &o.ring.width, &o.ring.height);
    o.config_toml = ResolvedConfig(app);
    const SynthSummary s = RunSynthImpl(o);
    std::cout << s.BriefReport();
    for (const std::string& w : s.warnings) std::cerr << "synth: warning: " << w << "\n";
  });
}

}  // namespace

int RunSynthCommand(int argc, char** argv) { return RunSynth(argc, argv); }

}  // namespace tripose
