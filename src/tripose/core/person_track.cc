#include "tripose/core/person_track.h"

#include <algorithm>
#include <limits>

namespace tripose {

bool PersonTrack::Detected(int64_t r) const {
  if (r < first_row || r >= end_row()) return false;
  const float* p = kp2d_px.at(r - first_row, 0);
  for (int j = 0; j < kp2d_px.joints; ++j)
    if (p[3 * j + 2] > 0.f) return true;
  return false;
}

int64_t PersonTrack::DetectedRows() const {
  int64_t n = 0;
  for (int64_t r = first_row; r < end_row(); ++r) n += Detected(r) ? 1 : 0;
  return n;
}

JointArray TrackOnSequence(const PersonTrack& track, int64_t rows) {
  JointArray a(rows, kNumJoints, 3, std::numeric_limits<float>::quiet_NaN());
  for (int64_t f = 0; f < rows; ++f)
    for (int j = 0; j < kNumJoints; ++j) a(f, j, 2) = 0.f;
  const int64_t begin = std::max<int64_t>(0, track.first_row), end = std::min(rows, track.end_row());
  for (int64_t r = begin; r < end; ++r)
    std::copy(track.kp2d_px.at(r - track.first_row, 0), track.kp2d_px.at(r - track.first_row, 0) + 3 * kNumJoints,
              a.at(r, 0));
  return a;
}

}  // namespace tripose
