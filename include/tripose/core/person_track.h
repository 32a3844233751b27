// PersonTrack: one person seen by one camera over consecutive rows of a
// sequence (capture format version 2, docs/capture_format.md "People").
// Written by the importer's tracker (io/people_tracking.h), matched across
// cameras by calib/people_matching.h.
#pragma once

#include <cstdint>

#include "tripose/core/joint_array.h"

namespace tripose {

struct PersonTrack {
  int id = 0;             // unique within (sequence, camera), >= 0
  int64_t first_row = 0;  // sequence row of kp2d_px row 0
  JointArray kp2d_px;     // (L,17,3) x px, y px, confidence; (NaN, NaN, 0) where not seen
  int64_t end_row() const { return first_row + kp2d_px.frames; }  // one past the last row
  // True when row r of the sequence has at least one present joint.
  bool Detected(int64_t r) const;
  int64_t DetectedRows() const;  // rows with at least one present joint
};

// The rows x 17 x 3 array of one track laid on the whole sequence (missing
// outside the track).
JointArray TrackOnSequence(const PersonTrack& track, int64_t rows);

}  // namespace tripose
