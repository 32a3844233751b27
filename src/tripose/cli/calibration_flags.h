// Command-line flags shared by `tripose calibrate` and `tripose triangulate`
// (the calibration settings). Internal to the pipeline layer.
#pragma once

#include <sstream>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>

#include "tripose/calib/people_matching.h"
#include "tripose/calib/self_calibration.h"
#include "tripose/core/error.h"
#include "tripose/core/split.h"

namespace tripose {

struct CalibrationFlags {
  std::string method = "default";
  bool no_view_filter = false;
  std::string bone_lengths;
  double subject_height_m = 0;
  bool no_refine_guessed_focal = false;
  std::string focal_model = "auto";
  bool no_focal_search = false;
  bool no_sync_subframe = false;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
};

inline void AddCalibrationFlags(CLI::App& app, CalibrationFlags* f, SelfCalibrationOptions* o) {
  app.add_option("--method", f->method,
                 "default: pool every frame's correspondences per camera pair, one rig, bundle adjustment; "
                 "paper: the paper's per-frame estimate (view filter, 8-point RANSAC, Hartley-Sturm, bone scale)")
      ->check(CLI::IsMember({"default", "paper"}))
      ->capture_default_str();
  app.add_option("--threads", f->threads, "worker threads")->check(CLI::Range(1, 256))->capture_default_str();
  app.add_option("--min-confidence", o->pooling.min_confidence,
                 "keypoints below this confidence are not used for calibration")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_flag("--view-filter", o->pooling.use_view_filter,
               "default method: pool only views passing the paper's filter (mean confidence >= 0.8, every joint "
               ">= 0.7)");
  app.add_flag("--no-view-filter", f->no_view_filter, "paper method: do not apply the 0.8/0.7 view filter");
  app.add_option("--sampson-threshold-px", o->pair.sampson_threshold_px,
                 "default method: RANSAC Sampson threshold of the pooled pairs, px")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--paper-threshold-px", o->paper.ransac_threshold_px,
                 "paper method: RANSAC threshold, px (divided by f_a + f_b in normalised coordinates)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--ba-max-frames", o->ba_max_frames,
                 "bundle adjustment over at most this many frames, evenly spread (0: no bundle adjustment)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--ba-rounds", o->ba_rounds, "bundle adjustment solves (each after the first drops outliers)")
      ->check(CLI::Range(1, 10))
      ->capture_default_str();
  app.add_option("--ba-loss-px", o->ba.loss_px, "Huber scale of the bundle adjustment, px (0: 2.5 robust sigmas)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--ba-outlier-px", o->outlier_px,
                 "observations above this reprojection error are left out of later rounds, px (0: max(12, 6 "
                 "robust sigmas))")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--ba-max-iterations", o->ba.max_iterations, "Levenberg-Marquardt iterations per solve")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--ba-camera-tolerance", o->ba.camera_tolerance,
                 "a solve also stops once two undamped iterations in a row moved no camera parameter by more than this (rotation in "
                 "radians, translation relative to the camera's distance, focal scale); 0: only the cost "
                 "tolerance and --ba-max-iterations stop it")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_flag("--no-refine-guessed-focal", f->no_refine_guessed_focal,
               "keep a guessed focal length (capture.json focal_is_guess: an import without --calib or --focal) "
               "fixed; by default it is estimated from the keypoints (a search over 0.5-2x the guess, then bundle "
               "adjustment)");
  app.add_option("--sync-max-s", o->sync.max_offset_s,
                 "--sync auto: search time offsets up to +- this many seconds (at the capture's fps)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_flag("--no-sync-subframe", f->no_sync_subframe,
               "--sync auto: keep whole-frame offsets (no sub-frame refinement with the calibrated rig)");
  app.add_option("--focal-model", f->focal_model,
                 "guessed focal lengths: shared = one focal for the cameras with the same image size and guess (one "
                 "camera model), per-camera = one each, auto = both, per camera only when it reprojects >= 2% "
                 "better")
      ->check(CLI::IsMember({"auto", "shared", "per-camera"}))
      ->capture_default_str();
  app.add_flag("--no-focal-search", f->no_focal_search,
               "guessed focal lengths: skip the search over factors 0.5-2 of the guess and the repeated solves; "
               "only the bundle adjustment refines them (from the guess, at most 0.7-1.3x per round)");
  app.add_flag("--refine-focal", o->ba.refine_focal,
               "also refine one focal-length scale per camera in the bundle adjustment (weakly observable: it trades "
               "against depth)");
  app.add_option("--bone-lengths", f->bone_lengths,
                 "scale prior: 16 comma-separated bone lengths in metres in H36M bone order (default: H36M means)");
  app.add_option("--subject-height", f->subject_height_m,
                 "scale prior: the subject's standing height in metres; the H36M mean bones scaled to it (they stand "
                 "for 1.81 m by the Drillis-Contini leg proportion). Default: the H36M means, unscaled");
}

// Applies the flags that need post-processing; call after parsing.
// Flags of the people matching (captures with every person, version 2).
inline void AddPeopleFlags(CLI::App& app, PeopleMatchingOptions* o) {
  app.add_option("--people-threshold", o->threshold_px,
                 "several people, before calibration: epipolar (Sampson) distance in px under which a joint of one "
                 "camera's track agrees with another camera's track")
      ->capture_default_str();
  app.add_option("--people-rig-threshold", o->calibrated_threshold_px,
                 "several people, with the rig known (triangulate): the same distance, px")
      ->capture_default_str();
  app.add_option("--people-min-inliers", o->min_inlier_ratio,
                 "several people: the least share of a track pair's joints that must agree for the two tracks to be "
                 "one person")
      ->capture_default_str();
  app.add_flag("--no-people-per-frame", [o](int64_t) { o->per_frame = false; },
               "several people, with the rig known: keep each track whole (no frame-by-frame reassignment)");
}

inline void ResolveCalibrationFlags(const CalibrationFlags& f, SelfCalibrationOptions* o) {
  o->method = ParseCalibrationMethod(f.method, "--method");
  o->threads = f.threads;
  o->paper.use_view_filter = !f.no_view_filter;
  o->refine_guessed_focal = !f.no_refine_guessed_focal;
  o->focal_model = ParseFocalModel(f.focal_model, "--focal-model");
  if (f.no_focal_search) o->focal_search_steps = 0;
  o->sync_subframe = !f.no_sync_subframe;
  if (!f.bone_lengths.empty()) {
    std::vector<double> b;
    for (const std::string& s : SplitComma(f.bone_lengths)) {
      try {
        b.push_back(std::stod(s));
      } catch (const std::exception&) {
        TRIPOSE_FAIL("--bone-lengths: '" << s << "' is not a number");
      }
    }
    TRIPOSE_CHECK(b.size() == 16, "--bone-lengths: expected 16 lengths, got " << b.size());
    o->scale.bone_lengths_m = b;
    o->paper.bone_lengths_m = b;
  }
  if (f.subject_height_m != 0) {
    TRIPOSE_CHECK(f.bone_lengths.empty(), "--subject-height and --bone-lengths: give one of them, not both");
    const std::vector<double> b = BoneLengthsForHeight(f.subject_height_m);
    std::ostringstream os;
    os << "--subject-height " << f.subject_height_m << " m";
    o->scale.bone_lengths_m = b;
    o->scale.prior_source = os.str();
    o->paper.bone_lengths_m = b;
  }
}

}  // namespace tripose
