// The capture format (docs/capture_format.md): a directory with capture.json,
// one float32 (F,17,3) keypoint .npy per sequence and camera, and an
// optional ground_truth block. Commands that estimate cameras or poses use
// ReadCapture() and the keypoints only; ReadGroundTruth() is for synth, eval
// and supervised training.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "tripose/core/joint_array.h"
#include "tripose/core/json.h"
#include "tripose/geometry/camera.h"
#include "tripose/io/people_tracking.h"

namespace tripose {

// The most frames a sequence may have (2 GB of float32 keypoints per camera;
// 55 hours at 50 fps): a larger count in capture.json is an error.
constexpr int64_t kMaxCaptureFrames = 10000000;
// The most frames x cameras a whole capture may have: calibrate and
// triangulate hold about 0.6 kB per camera and frame (2.9 GB at this bound,
// 4 cameras x 7 hours at 50 fps). A larger capture is an error at
// ReadCapture, before anything is allocated.
constexpr int64_t kMaxCaptureViewFrames = 5000000;
// The highest frame rate a capture or a synthetic motion may have (Hz).
constexpr double kMaxFps = 1000.0;

struct CaptureSequence {
  std::string name;
  int64_t frames = 0;
  // camera name -> keypoint file, relative to the capture directory.
  std::map<std::string, std::string> keypoint_files;
  // Version 2: every person each camera sees (docs/capture_format.md
  // "People"). camera name -> its tracks file and the tracks in it, in
  // file order: track k holds rows [first_row, first_row + rows) of the
  // sequence and the file's next `rows` entries.
  struct TrackSpan {
    int id = 0;
    int64_t first_row = 0;
    int64_t rows = 0;
  };
  struct PeopleFile {
    std::string file;  // (N,17,3) float32 .npy, N = the sum of the spans' rows
    std::vector<TrackSpan> spans;
  };
  std::map<std::string, PeopleFile> people_files;
  // The main person's keypoints in the detector's own layout, as imported
  // (docs/capture_format.md "Full keypoints"): the format (coco17, body25,
  // body25b, halpe26) and camera name -> (F,K,3) file. Empty: none.
  std::string full_format;
  std::map<std::string, std::string> full_files;
};

struct Capture {
  std::string dir;  // where capture.json lives
  std::string skeleton = "h36m17";
  double fps = 50.0;
  std::vector<Camera> cameras;  // intrinsics only; R, t are identity/zero
  std::vector<CaptureSequence> sequences;
  bool has_ground_truth = false;  // a ground_truth block is present (not parsed)

  int CameraIndex(const std::string& name) const;    // -1 when absent
  int SequenceIndex(const std::string& name) const;  // -1 when absent
  // Loads the (F,17,3) keypoints of one sequence seen by one camera. A camera
  // missing from the sequence gives all-NaN keypoints with confidence 0.
  JointArray LoadKeypoints(int sequence, int camera) const;
  // The (F,K,3) full keypoints of one sequence and camera (K of the
  // sequence's full_format); frames = 0 when the sequence has none, all
  // missing when the camera is not in it.
  JointArray LoadFullKeypoints(int sequence, int camera) const;
  // True when some sequence lists people (version 2).
  bool HasPeople() const;
  // Every person track of one camera in one sequence (version 2); empty when
  // the sequence lists none for that camera.
  std::vector<PersonTrack> LoadPeople(int sequence, int camera) const;
};

struct GroundTruth {
  // camera name -> camera with the true extrinsics (cam_from_world, metres)
  // and time offset (time_offset_frames: this camera's frame f + offset shows
  // the instant of poses3d_world frame f; 0 when the record has none).
  std::map<std::string, Camera> cameras;
  // sequence name -> (F,17,3) world poses in metres, world Z up.
  std::map<std::string, JointArray> poses3d_world;
  // Several people (synth --people): sequence name -> per person (F,17,3)
  // world poses, and camera name -> the true person of every row of that
  // camera's people file (-1: a row without a detection, or a false one).
  std::map<std::string, std::vector<JointArray>> people3d_world;
  std::map<std::string, std::map<std::string, std::vector<int>>> track_people;
};

Capture ReadCapture(const std::string& dir);
GroundTruth ReadGroundTruth(const Capture& capture);

// Writes capture.json and every keypoint file, atomically. `keypoints` is
// indexed [sequence][camera] in the order of capture.sequences / cameras.
// Keypoint paths are "<seq>/<camera>.npy"; an array with no frames for a
// sequence that has some means the camera does not see that sequence (no
// file; LoadKeypoints gives it all missing). When `gt` is given, its cameras'
// extrinsics and poses are written as the ground_truth block
// ("<seq>/gt_world.npy"). When `people` is given ([sequence][camera], every
// track of that camera), the capture is version 2 with a people file
// "<seq>/<camera>.people.npy" per camera that has tracks.
using CapturePeople = std::vector<std::vector<std::vector<PersonTrack>>>;
// When `full` is given ([sequence][camera]; an empty list for a sequence
// without), a sequence with a full_format gets "<seq>/<camera>.full.npy".
void WriteCapture(const std::string& dir, Capture capture, const std::vector<std::vector<JointArray>>& keypoints,
                  const GroundTruth* gt = nullptr, const CapturePeople* people = nullptr,
                  const std::vector<std::vector<JointArray>>* full = nullptr);

// Camera (de)serialisation shared by capture.json and cameras.json.
Json CameraIntrinsicsToJson(const Camera& c);
Camera CameraIntrinsicsFromJson(const Json& j, const std::string& where);

}  // namespace tripose
