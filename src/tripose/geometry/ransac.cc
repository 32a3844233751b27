#include "tripose/geometry/ransac.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "tripose/core/error.h"

namespace tripose {

void RansacOptions::Check() const {
  TRIPOSE_CHECK(std::isfinite(threshold) && threshold > 0,
                "RansacOptions.threshold: expected a positive finite value, got " << threshold);
  TRIPOSE_CHECK(confidence > 0 && confidence < 1,
                "RansacOptions.confidence: expected a value in (0, 1), got " << confidence);
  TRIPOSE_CHECK(min_iterations >= 0, "RansacOptions.min_iterations: expected >= 0, got " << min_iterations);
  TRIPOSE_CHECK(std::isfinite(lo_threshold_multiplier) && lo_threshold_multiplier >= 1,
                "RansacOptions.lo_threshold_multiplier: expected >= 1, got " << lo_threshold_multiplier);
  TRIPOSE_CHECK(lo_iterations >= 1, "RansacOptions.lo_iterations: expected >= 1, got " << lo_iterations);
  TRIPOSE_CHECK(max_iterations >= 1 && max_iterations >= min_iterations,
                "RansacOptions.max_iterations: expected >= 1 and >= min_iterations (" << min_iterations << "), got "
                                                                                      << max_iterations);
}

int64_t RansacRequiredIterations(double inlier_ratio, int sample_size, double confidence) {
  constexpr int64_t kHuge = std::numeric_limits<int32_t>::max();
  if (!(inlier_ratio > 0)) return kHuge;
  if (inlier_ratio >= 1) return 1;
  const double p_good = std::pow(inlier_ratio, sample_size);  // probability that a sample is all inliers
  if (p_good >= 1) return 1;
  const double denom = std::log1p(-p_good);
  if (!(denom < 0)) return kHuge;
  const double n = std::ceil(std::log1p(-confidence) / denom);
  if (!(n < static_cast<double>(kHuge))) return kHuge;
  return std::max<int64_t>(1, static_cast<int64_t>(n));
}

std::string RansacStats::BriefReport() const {
  std::ostringstream os;
  os << "RANSAC " << (success ? "success" : "FAILED") << ": " << num_inliers << "/" << inlier_mask.size()
     << " inliers (" << 100.0 * inlier_ratio << "%), " << iterations << " iterations, " << num_models
     << " models, score " << score;
  return os.str();
}

}  // namespace tripose
