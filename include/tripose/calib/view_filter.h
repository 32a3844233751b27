// The paper's view filter: a view (one camera in one frame) is left out when
// the mean confidence of its 17 joints is below 0.8 or any joint is below
// 0.7. A missing joint has confidence 0, so a view with a missing joint never
// passes.
#pragma once

#include "tripose/calib/observations.h"

namespace tripose {

struct ViewFilterOptions {
  double min_mean_confidence = 0.8;   // mean of the 17 confidences, [0, 1]
  double min_joint_confidence = 0.7;  // every joint's confidence, [0, 1]
  void Check() const;                 // throws Error on a value outside [0, 1]
};

// `frame` is a 17 x num_cameras block (NormalizedSequence::frame()).
bool PassesViewFilter(const NormalizedObs* frame, int camera, int num_cameras, const ViewFilterOptions& options);

}  // namespace tripose
