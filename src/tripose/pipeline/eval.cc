#include "tripose/pipeline/eval.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/geometry/rotation.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"

namespace tripose {

void EvalOptions::Check() const {
  TRIPOSE_CHECK(!pred.empty(), "eval: --pred is required");
  TRIPOSE_CHECK(!gt.empty(), "eval: --gt is required");
  TRIPOSE_CHECK(PathExists(pred), pred << ": prediction directory not found");
}

namespace {

double Coverage(const JointArray& a) {
  if (a.frames == 0) return 0;
  int64_t ok = 0;
  for (int64_t f = 0; f < a.frames; ++f) {
    bool all = true;
    for (int j = 0; j < a.joints && all; ++j)
      for (int k = 0; k < 3; ++k) all = all && std::isfinite(a(f, j, k));
    ok += all;
  }
  return static_cast<double>(ok) / a.frames;
}

}  // namespace

EvalResult RunEvalImpl(const EvalOptions& o) {
  o.Check();
  const Capture cap = ReadCapture(o.gt);
  TRIPOSE_CHECK(cap.has_ground_truth, JoinPath(o.gt, "capture.json") << ": has no ground_truth block to score against");
  const GroundTruth gt = ReadGroundTruth(cap);

  std::string camera = o.camera;
  const std::string meta_path = JoinPath(o.pred, "prediction.json");
  if (camera.empty() && PathExists(meta_path)) {
    Json meta = ReadJsonFile(meta_path);
    if (meta.contains("camera") && meta["camera"].is_string()) camera = meta["camera"].get<std::string>();
  }

  EvalResult r;
  double sum_m = 0, sum_n = 0, sum_p = 0;
  int64_t n_frames = 0, n_total = 0;
  double cov_sum = 0;
  for (const CaptureSequence& seq : cap.sequences) {
    if (!o.seqs.empty() && std::find(o.seqs.begin(), o.seqs.end(), seq.name) == o.seqs.end()) continue;
    auto git = gt.poses3d_world.find(seq.name);
    if (git == gt.poses3d_world.end()) continue;
    const std::string flat = JoinPath(o.pred, seq.name + ".npy");
    const std::string world = JoinPath(o.pred, seq.name + "/pose3d_world.npy");
    EvalSequenceResult s;
    s.name = seq.name;
    JointArray pred, ref;
    if (PathExists(flat)) {
      // A lifter's output: root-relative, in one camera's frame.
      const std::string cam_name = camera.empty() ? cap.cameras[0].name : camera;
      auto cit = gt.cameras.find(cam_name);
      TRIPOSE_CHECK(cit != gt.cameras.end(), o.gt << ": ground truth has no camera '" << cam_name << "'");
      s.source = flat;
      s.frame = "camera " + cam_name;
      pred = ReadJointArray(flat, 3);
      // Frame f of the prediction is this camera's frame f: the instant
      // f - offset of an unsynchronised camera.
      ref = WorldToCamPoses(cit->second.time_offset_frames != 0.0
                                ? ShiftFrames(git->second, -cit->second.time_offset_frames)
                                : git->second,
                            cit->second);
    } else if (PathExists(world)) {
      // A triangulation: its world is camera 0 of the calibrated rig.
      auto cit = gt.cameras.find(cap.cameras[0].name);
      TRIPOSE_CHECK(cit != gt.cameras.end(), o.gt << ": ground truth has no camera '" << cap.cameras[0].name << "'");
      s.source = world;
      s.frame = "camera " + cap.cameras[0].name + " (calibrated world)";
      pred = ReadJointArray(world, 3);
      // Its frames are camera 0's (the rig's timeline).
      ref = WorldToCamPoses(cit->second.time_offset_frames != 0.0
                                ? ShiftFrames(git->second, -cit->second.time_offset_frames)
                                : git->second,
                            cit->second);
    } else {
      continue;
    }
    TRIPOSE_CHECK(pred.frames == ref.frames,
                  s.source << ": has " << pred.frames << " frames, ground truth has " << ref.frames);
    s.errors = ScorePoses(pred, ref);
    s.frames_total = pred.frames;
    s.coverage = Coverage(pred);
    if (s.errors.frames > 0) {  // an unscored sequence is NaN; NaN * 0 would poison the overall mean
      sum_m += s.errors.mpjpe_mm * s.errors.frames;
      sum_n += s.errors.n_mpjpe_mm * s.errors.frames;
      sum_p += s.errors.p_mpjpe_mm * s.errors.frames;
    }
    n_frames += s.errors.frames;
    n_total += s.frames_total;
    cov_sum += s.coverage * s.frames_total;
    r.sequences.push_back(s);
  }
  TRIPOSE_CHECK(!r.sequences.empty(), o.pred << ": no prediction matches a ground-truth sequence of " << o.gt
                                             << " (expected <seq>.npy or <seq>/pose3d_world.npy)");
  if (n_frames > 0) {
    r.overall.mpjpe_mm = sum_m / n_frames;
    r.overall.n_mpjpe_mm = sum_n / n_frames;
    r.overall.p_mpjpe_mm = sum_p / n_frames;
  } else {  // nothing could be scored: NaN (null in the JSON), as ScorePoses, not 0 mm
    r.overall.mpjpe_mm = r.overall.n_mpjpe_mm = r.overall.p_mpjpe_mm = std::numeric_limits<double>::quiet_NaN();
  }
  r.overall.frames = n_frames;
  r.overall.frames_skipped = n_total - n_frames;
  r.coverage = n_total ? cov_sum / n_total : 0;

  if (!o.cameras.empty()) {
    const RigFile rig = ReadCamerasFile(o.cameras);
    std::vector<Camera> truth;
    for (const auto& [name, cam] : gt.cameras) {
      truth.push_back(cam);
      truth.back().name = name;
    }
    r.pair_rotation_error_deg = RelativeRotationErrorsDeg(rig.cameras, truth);
    if (!r.pair_rotation_error_deg.empty()) {
      std::vector<double> v = r.pair_rotation_error_deg;
      std::sort(v.begin(), v.end());
      r.rotation_error_median_deg = v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
      r.rotation_error_max_deg = v.back();
    }
  }
  if (!o.json_out.empty()) WriteJsonFile(o.json_out, r.ToJson());
  return r;
}

Json EvalResult::ToJson() const {
  Json j;
  j["format"] = "tripose-eval";
  j["units"] = "mm";
  j["sequences"] = Json::array();
  for (const auto& s : sequences)
    j["sequences"].push_back({{"name", s.name},
                              {"source", s.source},
                              {"frame", s.frame},
                              {"mpjpe", s.errors.mpjpe_mm},
                              {"n_mpjpe", s.errors.n_mpjpe_mm},
                              {"p_mpjpe", s.errors.p_mpjpe_mm},
                              {"frames_scored", s.errors.frames},
                              {"frames_total", s.frames_total},
                              {"coverage", s.coverage}});
  j["overall"] = {{"mpjpe", overall.mpjpe_mm},
                  {"n_mpjpe", overall.n_mpjpe_mm},
                  {"p_mpjpe", overall.p_mpjpe_mm},
                  {"frames_scored", overall.frames},
                  {"frames_skipped", overall.frames_skipped},
                  {"coverage", coverage}};
  if (!pair_rotation_error_deg.empty()) {
    j["cameras"] = {{"pair_rotation_error_deg", pair_rotation_error_deg},
                    {"median_deg", rotation_error_median_deg},
                    {"max_deg", rotation_error_max_deg}};
  }
  return j;
}

std::string EvalResult::Table() const {
  std::ostringstream os;
  os << std::fixed << std::setprecision(1);
  os << std::left << std::setw(24) << "sequence" << std::right << std::setw(10) << "MPJPE" << std::setw(10) << "N-MPJPE"
     << std::setw(10) << "P-MPJPE" << std::setw(9) << "frames" << std::setw(10) << "coverage"
     << "\n";
  auto row = [&](const std::string& n, const PoseErrorSummary& e, double cov) {
    os << std::left << std::setw(24) << n << std::right << std::setw(10) << e.mpjpe_mm << std::setw(10) << e.n_mpjpe_mm
       << std::setw(10) << e.p_mpjpe_mm << std::setw(9) << e.frames << std::setw(9) << cov * 100 << "%\n";
  };
  for (const auto& s : sequences) row(s.name, s.errors, s.coverage);
  row("overall", overall, coverage);
  os << "(mm, root-relative; frame: " << (sequences.empty() ? "" : sequences[0].frame) << ")\n";
  if (!pair_rotation_error_deg.empty()) {
    os << std::setprecision(3) << "relative rotation error: median " << rotation_error_median_deg << " deg, max "
       << rotation_error_max_deg << " deg over " << pair_rotation_error_deg.size() << " pairs\n";
  }
  return os.str();
}

}  // namespace tripose
