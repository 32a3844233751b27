// OpenPose output: a folder of per-frame JSON files (--write_json), one
// folder per camera, BODY_25 or BODY_25B (keypoint_formats.h), or
// MediaPipe BlazePose's 33 landmarks in the same JSON (99 numbers per
// person, as Pose2Sim's MediaPipe converter writes them; found by the count).
//
//   {"version":1.3,"people":[{"person_id":[-1],"pose_keypoints_2d":[x,y,c, ...75 numbers], ...}]}
//
// - Files are the *.json of the folder (not recursive), in the order of the
//   frame number in their names (FrameNumbersFromNames in detections.h).
// - A person with no or an empty "pose_keypoints_2d" is no detection (Pose2Sim's
//   person association writes {} for a frame where nobody was matched). An
//   empty "people" list gives a frame with every joint missing (NaN, NaN, 0).
// - OpenPose writes (0, 0, 0) for an undetected keypoint: confidence 0 means
//   missing.
// - BODY_25 and BODY_25B both have 25 keypoints and the same feet (19-24).
//   With format "auto" they are told apart by which keypoints sit next to
//   the heels (LHeel 21, RHeel 24): BODY_25's ankles are 14 and 11, BODY_25B's
//   are 15 and 16 (11 and 14 are BODY_25B's LHip and RKnee, 15 and 16 are
//   BODY_25's eyes). Per person with those six keypoints,
//       log((|k11 - k24| + |k14 - k21|) / (|k16 - k24| + |k15 - k21|))
//   and the median over the folder: negative is BODY_25, positive BODY_25B
//   (Pose2Sim demo, BODY_25B: median +2.5 to +2.9, minimum +1.3 over 398
//   people). When no person has them, BODY_25's Neck (1) and MidHip (8) lie
//   halfway between the shoulders (2, 5) and the hips (9, 12): the median of
//   |k1 - mid(k2,k5)| and |k8 - mid(k9,k12)| over the box diagonal is below
//   0.1 for BODY_25 (about 0.2 for BODY_25B on the demo). With neither test
//   possible the format must be given.
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "tripose/io/detections.h"

namespace tripose {

struct OpenPoseOptions {
  std::string format = "auto";  // auto | body25 | body25b | blazepose
  PersonSelectOptions select;
  // Called after each file is read with (files read, files in all); null: none.
  std::function<void(int64_t, int64_t)> progress;

  void Check() const;
};

// The people of one OpenPose JSON document (`name` is used in errors).
std::vector<PersonDetection> ParseOpenPoseJson(const std::string& text, const std::string& name);

// The *.json files of `dir` as (path, frame number), in frame order.
std::vector<std::pair<std::string, int64_t>> ListOpenPoseFiles(const std::string& dir);

struct OpenPoseFormatGuess {
  KeypointFormat format = KeypointFormat::kBody25B;
  std::string test;        // "feet" or "midpoints"
  int people_tested = 0;   // measurements the test used
  double statistic = 0.0;  // the median above (unitless)
};
// Tells BODY_25 from BODY_25B (see above). Throws Error naming `where` when
// no person can be tested.
OpenPoseFormatGuess DetectOpenPoseFormat(const std::vector<DetectionFrame>& frames, const std::string& where);

// Reads a folder: one row per file, the main person mapped to H36M-17.
KeypointTrack ReadOpenPose(const std::string& dir, const OpenPoseOptions& options = {});

}  // namespace tripose
