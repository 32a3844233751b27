#include "tripose/calib/view_filter.h"

#include "tripose/core/error.h"

namespace tripose {

void ViewFilterOptions::Check() const {
  TRIPOSE_CHECK(min_mean_confidence >= 0 && min_mean_confidence <= 1,
                "ViewFilterOptions.min_mean_confidence: expected a value in [0, 1], got " << min_mean_confidence);
  TRIPOSE_CHECK(min_joint_confidence >= 0 && min_joint_confidence <= 1,
                "ViewFilterOptions.min_joint_confidence: expected a value in [0, 1], got " << min_joint_confidence);
}

bool PassesViewFilter(const NormalizedObs* frame, int camera, int num_cameras, const ViewFilterOptions& options) {
  double sum = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    const double w = frame[j * num_cameras + camera].w;
    if (w < options.min_joint_confidence) return false;
    sum += w;
  }
  return sum >= options.min_mean_confidence * kNumJoints;
}

}  // namespace tripose
