// Every person a camera sees, tracked over time (capture format version 2,
// docs/capture_format.md "People").
//
// Input: per frame, the detections of one camera already mapped to H36M-17
// (51 floats each: x px, y px, confidence). Output: tracks, each a run of
// consecutive rows of the sequence, one detection or a missing row
// (NaN, NaN, 0) per row.
//
// Assignment. At each frame the tracks seen at most `max_gap` frames ago are
// candidates. The cost of (track, detection) is
//     d = sum_j w_j |x_j - p_j| / sum_j w_j / s,   w_j = min(c_j, c'_j),
// over the joints present in both (p_j: the track's last position of joint j,
// moved by its last velocity for at most 3 frames), s = max(diagonal of the
// track's last box, diagonal of the detection's box, 20 px). With fewer than 3
// shared joints the box centres stand in. A pair with d > gate * (1 + 0.25 g)
// (g: frames since the track was seen, minus one) is never assigned; among
// the rest, a matching cascade: the tracks seen in the previous frame are
// assigned first (Hungarian, the most pairs, then the least total cost),
// then those unseen for one frame on the detections left, and so on; so a
// track back from an occlusion never takes the detection of a track that
// saw it a frame ago. A detection left over starts a track.
//
// Detector ids. When a detection carries a detector track id (AlphaPose idx,
// OpenPose person_id >= 0) and use_source_ids is set, a detection whose id is
// the id of a candidate track goes to that track when its cost passes the
// gate; when it does not (the id "jumps" across the image), the jump is
// counted and the detection is assigned like one without an id.
//
// More than `max_people` detections in a frame: the largest (box area x mean
// confidence) are kept, the rest counted in `detections_dropped`.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tripose/core/person_track.h"

namespace tripose {

struct TrackingOptions {
  int max_gap = 10;           // frames a track may go unseen and continue (>= 0)
  double gate = 0.3;          // unitless: most cost (mean joint distance / person size) of an assignment
  int max_people = 100;       // detections kept per frame (>= 1)
  float min_confidence = 0.f; // keypoints with confidence <= this are missing, in [0, 1)
  bool use_source_ids = true; // follow the detector's track ids when they pass the gate

  void Check() const;
};

// One H36M-17 detection of one frame.
struct TrackerDetection {
  std::vector<float> kp;   // 17 * 3: x px, y px, confidence
  int64_t source_id = -1;  // the detector's track id, -1: none
};

struct TrackerFrame {
  int64_t row = 0;  // row of the sequence (0-based), strictly increasing over frames
  std::vector<TrackerDetection> people;
};

struct TrackingStats {
  int64_t frames = 0;               // frames given
  int64_t detections = 0;           // detections with at least one present joint (kept)
  int64_t detections_dropped = 0;   // over max_people in their frame
  int64_t empty_detections = 0;     // detections without any present joint (ignored)
  int64_t frames_without_people = 0;
  int64_t frames_with_several = 0;  // frames with more than one detection
  int max_people_in_frame = 0;
  int64_t tracks = 0;
  int64_t single_frame_tracks = 0;  // tracks detected in one row only
  int64_t source_id_jumps = 0;      // a detector id that failed the gate (see above)
  int64_t source_ids_used = 0;      // assignments that followed a detector id

  std::string BriefReport() const;
  void Add(const TrackingStats& o);
};

struct PeopleTracks {
  std::vector<PersonTrack> tracks;  // ordered by first_row, then id; ids 0..n-1 in that order
  TrackingStats stats;
};

// Tracks the people of one camera over `rows` rows (every frame's row < rows).
PeopleTracks TrackPeople(const std::vector<TrackerFrame>& frames, int64_t rows, const TrackingOptions& options = {});

}  // namespace tripose
