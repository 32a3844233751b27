// What the detector readers (openpose.h, alphapose.h, coco.h) share: the
// people detected in each frame, the choice of the main person, frame
// numbers taken from file names, and the per-camera result (a track of
// H36M-17 keypoints).
//
// Main person. In every frame each detected person gets
//     score = bbox_area_px2 * mean_confidence * (1 + continuity * IoU(bbox, previous pick))
// where bbox is the box around the person's present keypoints, the mean
// confidence is over all K keypoints (missing ones count 0), and the previous
// pick is the last picked person's box if it was picked at most `max_gap`
// frames earlier (otherwise the term is 0). The highest score wins. A frame
// with no person, or whose people have no present keypoint, gives all joints
// missing (NaN, NaN, 0).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "tripose/core/joint_array.h"
#include "tripose/io/keypoint_formats.h"

namespace tripose {

struct PersonDetection {
  std::vector<float> kp;  // K * 3: x px, y px, confidence (detector layout)
  double score = -1.0;    // the detector's person score when it gives one, else -1
  int64_t source_id = -1; // the detector's track id (AlphaPose idx, OpenPose person_id) when >= 0
};

struct DetectionFrame {
  int64_t frame_number = 0;
  std::vector<PersonDetection> people;
};

struct PersonSelectOptions {
  double continuity = 4.0;     // unitless weight of the IoU with the previous pick (0: size x confidence only)
  int max_gap = 10;            // frames: a previous pick older than this is forgotten
  float min_confidence = 0.f;  // keypoints with confidence <= this are missing (unitless, >= 0)

  void Check() const;
};

struct TrackStats {
  int64_t frames = 0;               // rows of the track
  int64_t frames_with_person = 0;   // rows where a person was picked
  int64_t multi_person_frames = 0;  // rows with more than one candidate
  int64_t jumps = 0;                // picks whose box does not overlap the previous pick (IoU < 0.1)
  double joints_present = 0.0;      // fraction of the 17 joints x rows that are present
  double mean_confidence = 0.0;     // mean confidence of the present joints

  std::string BriefReport() const;
};

// The result of reading one camera's detections.
struct KeypointTrack {
  std::string source;  // the folder or file it came from
  KeypointFormat format = KeypointFormat::kCoco17;
  std::vector<int64_t> frame_numbers;  // one per row, strictly increasing
  JointArray kp2d_px;                  // (rows, 17, 3) H36M-17: x px, y px, confidence
  // The same main pick in the detector's own layout (rows, K, 3), K =
  // KeypointCount(format); a keypoint that is not present is (NaN, NaN, 0).
  JointArray kp_full_px;
  TrackStats stats;
  // Every detection read (the readers fill it; detector layout), for
  // tracking every person (people_tracking.h).
  std::vector<DetectionFrame> detections;
};

// Axis-aligned box of the present keypoints of a person (K*3 floats);
// valid=false when none is present.
struct Box {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool valid = false;
  double Area() const { return valid ? (x1 - x0) * (y1 - y0) : 0.0; }
};
Box PersonBox(const std::vector<float>& kp, float min_confidence = 0.f);
double BoxIoU(const Box& a, const Box& b);

// Picks the main person in every frame (frames in increasing frame_number),
// maps it into H36M-17 and fills the stats. `frames` must be sorted by
// frame number, without duplicates; every person's kp must have
// KeypointCount(format) * 3 numbers.
KeypointTrack SelectMainPerson(const std::vector<DetectionFrame>& frames, KeypointFormat format,
                               const PersonSelectOptions& options, const std::string& source);

// Frame numbers from file names or image ids, one per name. Each name is cut
// into its groups of decimal digits; when all names have the same number of
// groups, the frame number is the last group position whose values differ
// between all names ("cam01.0007.json" -> 7, "vid_000000000012_keypoints.json"
// -> 12); otherwise the last group of each name. A single name gives its last
// group (0 when it has no digits). Throws Error naming `where` when the
// numbers are not all distinct or a name has no digits.
std::vector<int64_t> FrameNumbersFromNames(const std::vector<std::string>& names, const std::string& where);

// The *.json files of a folder of per-frame detector files (OpenPose,
// MMPose's --pred-out-dir), not recursive, as (path, frame number) in frame
// order (FrameNumbersFromNames of the file stems). Throws Error naming `dir`
// when it is not a folder (`what`: "a folder of OpenPose JSON files"), holds
// no .json file, more than 10,000,000, or cannot be listed.
std::vector<std::pair<std::string, int64_t>> ListJsonFrameFiles(const std::string& dir, const std::string& what);

}  // namespace tripose
