#include "tripose/calib/scale.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/statistics.h"
#include "tripose/core/skeleton.h"

namespace tripose {

void ScaleOptions::Check() const {
  TRIPOSE_CHECK(
      bone_lengths_m.empty() || bone_lengths_m.size() == H36mBones().size(),
      "ScaleOptions.bone_lengths_m: expected " << H36mBones().size() << " bone lengths, got " << bone_lengths_m.size());
  for (double b : bone_lengths_m)
    TRIPOSE_CHECK(std::isfinite(b) && b > 0, "ScaleOptions.bone_lengths_m: bone lengths must be positive, got " << b);
  TRIPOSE_CHECK(
      min_bones_per_frame >= 1 && min_bones_per_frame <= static_cast<int>(H36mBones().size()),
      "ScaleOptions.min_bones_per_frame: expected 1.." << H36mBones().size() << ", got " << min_bones_per_frame);
}

const std::vector<double>& ScaleOptions::Prior() const {
  return bone_lengths_m.empty() ? H36mMeanBoneLengths() : bone_lengths_m;
}

std::string ScaleEstimate::BriefReport() const {
  std::ostringstream os;
  if (!ok) return "scale: no frame with enough measurable bones";
  os << "scale " << scale << " from " << bones_used << " bones in " << frames_used << " frames (relative MAD "
     << ratio_mad << ", statistical uncertainty " << 100.0 * relative_uncertainty << "%)";
  return os.str();
}

ScaleEstimate EstimateScaleFromBones(const std::vector<const JointArray*>& poses, const ScaleOptions& options) {
  options.Check();
  const auto& bones = H36mBones();
  const std::vector<double>& prior = options.Prior();
  std::vector<double> ratios, frame_ratios, frame_medians;
  ScaleEstimate est;
  for (const JointArray* a : poses) {
    TRIPOSE_CHECK(a && a->joints == kNumJoints && a->channels == 3, "EstimateScaleFromBones: poses must be (F,17,3)");
    for (int64_t f = 0; f < a->frames; ++f) {
      frame_ratios.clear();
      for (size_t b = 0; b < bones.size(); ++b) {
        const float* p = a->at(f, bones[b].first);
        const float* q = a->at(f, bones[b].second);
        const double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
        const double len = std::sqrt(dx * dx + dy * dy + dz * dz);
        if (!std::isfinite(len) || !(len > 0)) continue;
        frame_ratios.push_back(prior[b] / len);
      }
      if (static_cast<int>(frame_ratios.size()) < options.min_bones_per_frame) continue;
      ++est.frames_used;
      ratios.insert(ratios.end(), frame_ratios.begin(), frame_ratios.end());
      frame_medians.push_back(Median(frame_ratios));
    }
  }
  if (ratios.empty()) return est;
  est.bones_used = static_cast<int64_t>(ratios.size());
  est.scale = Median(ratios);
  for (double& r : ratios) r = std::abs(r - est.scale);
  est.ratio_mad = Median(ratios) / est.scale;
  for (double& m : frame_medians) m = std::abs(m - est.scale);
  est.relative_uncertainty =
      RobustSigmaOfAbs(frame_medians) / est.scale / std::sqrt(static_cast<double>(frame_medians.size()));
  est.ok = std::isfinite(est.scale) && est.scale > 0;
  return est;
}

double SkeletonScaleToPrior(const double* x, const std::vector<double>& prior) {
  const auto& bones = H36mBones();
  double measured = 0, wanted = 0;
  for (size_t b = 0; b < bones.size(); ++b) {
    const double* p = x + 3 * bones[b].first;
    const double* q = x + 3 * bones[b].second;
    const double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
    const double len = std::sqrt(dx * dx + dy * dy + dz * dz);
    if (!std::isfinite(len)) continue;
    measured += len;
    wanted += prior[b];
  }
  if (!(measured > 0)) return 0;
  return wanted / measured;
}

}  // namespace tripose
