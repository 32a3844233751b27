// Which track of camera A is which person in camera B: matching every
// person's tracks (core/person_track.h) across the cameras, before
// calibration from the epipolar geometry the people themselves define, and
// once the rig is known from the rig's.
//
// 1. Per camera pair (a, b), the candidates are the track pairs that share
//    at least min_overlap_frames detected rows and min_correspondences
//    joints (confidence >= min_confidence; up to max_frames rows spread
//    evenly over the overlap). Each joint correspondence is a pair of
//    undistorted normalised points. Before calibration a candidate also
//    needs min_distinct correspondences that differ from every other of
//    their joint by 2 x the threshold in one of the views: a person who
//    stands still gives about 17 and fits almost any epipolar geometry, so
//    that such a pairing cannot be tested until the rig is known.
// 2. The model. Uncalibrated: for the max_hypotheses candidates with the
//    most correspondences, an essential-matrix RANSAC on that candidate's
//    correspondences alone (threshold: max(threshold_px, threshold_share x
//    the person's size in px) / mean focal of the pair). Calibrated: the rig's E_ab = [t_ab]x R_ab, one model.
// 3. Under a model every candidate gets its inlier share (weighted by the
//    confidences; Sampson distance <= the threshold). Pairs with a share
//    >= min_inlier_ratio are matchable; the pairing is the one-to-one
//    assignment with the most inliers (Hungarian), plus, strongest first,
//    every other matchable pair whose tracks do not overlap in time with
//    their other partners (a person whose track broke, in one camera or in
//    both at different times). Its score is its total
//    inlier count; the best model's pairing is the pair's matches. People
//    who move independently fit one rig only when each is paired with
//    themselves: a wrong pairing fits its own model at best and then
//    explains no other person.
// 4. People: the matches of all pairs, strongest first, join (camera,
//    track) nodes into people (union-find) unless the join would put two
//    tracks of one camera that overlap in time into one person, or its
//    inlier share is below min_relative_ratio x the median share of the
//    joins already in the two (another person fitting a model of its own:
//    a camera that sees only someone else). A person is
//    its tracks per camera; people are ordered by their detected (camera,
//    row) count, most first (person 0 is the main person).
// 5. Calibrated only, frame by frame: in every row, each camera's
//    detections are assigned again to the people seen by at least two other
//    cameras in that row, by the median Sampson distance to the person's
//    detections in the other cameras (Hungarian, gated by the threshold);
//    this undoes identity switches inside one camera's tracks (people
//    crossing) and counts them. A person whom no detection fits keeps their
//    own (the triangulation's view RANSAC judges it), unless another person
//    was given it. A person seen by one other camera only keeps the
//    detection when it fits that camera's, else it is left out (two views
//    that disagree cannot say which is wrong, and a 3D point from them
//    would look right).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tripose/core/json.h"
#include "tripose/core/person_track.h"
#include "tripose/geometry/camera.h"

namespace tripose {

struct PeopleMatchingOptions {
  int min_overlap_frames = 5;     // detected rows two tracks must share to be compared
  int min_correspondences = 60;   // joint correspondences a candidate needs
  int min_distinct = 60;          // uncalibrated: of them at least this many 2 x threshold apart (a person who
                                  // stands still fits almost any epipolar geometry and cannot be matched yet)
  int max_frames = 300;           // rows per candidate used, spread evenly over the overlap
  int max_hypotheses = 12;        // uncalibrated: candidates tried as the model, per camera pair
  int ransac_iterations = 300;    // uncalibrated: essential-matrix samples per hypothesis
  // Sampson inlier threshold: the larger of a distance in px and a share of
  // the person's size (the larger median box diagonal of the two tracks,
  // px): detector noise grows with the person's size in the image. Divided
  // by the pair's mean focal.
  double threshold_px = 10.0;
  double threshold_share = 0.025;
  double calibrated_threshold_px = 10.0;     // the same with the rig known (steps 3 and 5)
  double calibrated_threshold_share = 0.02;
  double min_inlier_ratio = 0.5;  // a candidate with a smaller inlier share is never a match
  double min_relative_ratio = 0.6;  // a join below this x the person's median share of earlier joins is refused
  double min_confidence = 0.3;    // joints below this confidence are not used
  bool per_frame = true;          // calibrated: step 5

  void Check() const;
};

struct TrackMatch {
  int track_a = 0, track_b = 0;
  int64_t correspondences = 0;
  double inliers = 0.0;      // weighted inlier count under the pair's model
  double inlier_ratio = 0.0; // inliers / weighted correspondences
};

struct CameraPairMatching {
  int cam_a = 0, cam_b = 0;
  int candidates = 0;   // track pairs compared
  int static_candidates = 0;  // uncalibrated: pairs left out for too little motion (min_distinct)
  int hypotheses = 0;   // models tried
  std::vector<TrackMatch> matches;
};

// One person: per camera, the track (index into that camera's list) seen in
// each row, -1 where the camera does not see the person.
struct MatchedPerson {
  std::vector<std::vector<int>> track_at;  // [camera][row]
  int64_t detections = 0;                  // detected (camera, row) slots
  int cameras = 0;                         // cameras that see the person in some row
  int64_t first_row = 0, end_row = 0;      // rows with a detection: [first_row, end_row)
  int64_t rows_two_views = 0;              // rows seen by at least 2 cameras
};

struct PeopleMatchingResult {
  std::vector<MatchedPerson> people;  // most detections first
  std::vector<CameraPairMatching> pairs;
  bool calibrated = false;
  int64_t tracks = 0;                 // tracks given, all cameras
  int64_t tracks_unmatched = 0;       // in no person with another camera
  int64_t joins_refused = 0;          // step 4: matches far below the person's other inlier shares
  int64_t per_frame_reassigned = 0;   // step 5: (camera, row) detections moved to another person
  int64_t per_frame_detached = 0;     // step 5: detections that fit no person and were left out
  std::vector<std::string> warnings;
  double seconds = 0.0;

  std::string BriefReport() const;
  Json ToJson(const std::vector<Camera>& cameras) const;
};

// tracks[c]: every track of camera c over `rows` rows. `cameras`: the
// intrinsics, and with calibrated = true also the extrinsics (cam_from_world).
// Time offsets are the caller's: tracks must be on one timeline.
PeopleMatchingResult MatchPeople(const std::vector<Camera>& cameras, const std::vector<std::vector<PersonTrack>>& tracks,
                                 int64_t rows, bool calibrated, const PeopleMatchingOptions& options = {});

// One person's keypoints per camera, (rows,17,3) each (missing where the
// camera does not see the person).
std::vector<JointArray> PersonKeypoints(const MatchedPerson& person,
                                        const std::vector<std::vector<PersonTrack>>& tracks, int64_t rows);

}  // namespace tripose
