#include "tripose/io/openpose.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <initializer_list>
#include <numeric>

#include "tripose/core/error.h"
#include "tripose/core/statistics.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"

namespace tripose {

namespace {

constexpr int kOpenPoseKeypoints = 25;
constexpr int kBlazePoseKeypoints = 33;
constexpr double kBody25ResidualThreshold = 0.1;

}  // namespace

void OpenPoseOptions::Check() const {
  TRIPOSE_CHECK(format == "auto" || format == "body25" || format == "body25b" || format == "blazepose",
                "openpose: --format must be auto, body25, body25b or blazepose, got '" << format << "'");
  select.Check();
}

namespace {

// A detector track id: a non-negative integer, or a list whose first entry
// is one (OpenPose writes [-1], AlphaPose [0.0] or 0); anything else is -1.
int64_t SourceId(const Json& person, const char* key) {
  auto it = person.find(key);
  if (it == person.end()) return -1;
  const Json* v = &*it;
  if (v->is_array()) {
    if (v->empty()) return -1;
    v = &(*v)[0];
  }
  if (!v->is_number()) return -1;
  const double x = v->get<double>();
  if (!std::isfinite(x) || x < 0 || x >= 1e15 || x != std::floor(x)) return -1;
  return static_cast<int64_t>(x);
}

}  // namespace

std::vector<PersonDetection> ParseOpenPoseJson(const std::string& text, const std::string& name) {
  const Json j = ParseJson(text, name);
  TRIPOSE_CHECK(j.is_object(), name << ": expected an OpenPose JSON object with a 'people' list");
  const Json& people = RequireField(j, "people", name);
  TRIPOSE_CHECK(people.is_array(), name << ": field 'people' must be a list");
  std::vector<PersonDetection> out;
  for (size_t p = 0; p < people.size(); ++p) {
    const Json& person = people[p];
    TRIPOSE_CHECK(person.is_object(), name << ": people[" << p << "] must be an object");
    auto it = person.find("pose_keypoints_2d");
    if (it == person.end() || it->is_null()) continue;
    TRIPOSE_CHECK(it->is_array(), name << ": people[" << p << "].pose_keypoints_2d must be a list of numbers");
    if (it->empty()) continue;
    TRIPOSE_CHECK(it->size() == 3 * kOpenPoseKeypoints || it->size() == 3 * kBlazePoseKeypoints,
                  name << ": people[" << p << "].pose_keypoints_2d has " << it->size()
                       << " numbers, expected 75 (25 keypoints x (x, y, confidence): BODY_25 or BODY_25B) or 99 "
                          "(MediaPipe BlazePose's 33, as Pose2Sim's converter writes them)");
    PersonDetection d;
    d.kp.resize(it->size());
    for (size_t i = 0; i < it->size(); ++i) {
      const Json& v = (*it)[i];
      TRIPOSE_CHECK(v.is_number(), name << ": people[" << p << "].pose_keypoints_2d[" << i << "] is not a number");
      const double x = v.get<double>();
      TRIPOSE_CHECK(std::isfinite(x) && std::abs(x) < 1e9,
                    name << ": people[" << p << "].pose_keypoints_2d[" << i << "] is not a finite number below 1e9");
      d.kp[i] = static_cast<float>(x);
    }
    d.source_id = SourceId(person, "person_id");
    out.push_back(std::move(d));
  }
  return out;
}

std::vector<std::pair<std::string, int64_t>> ListOpenPoseFiles(const std::string& dir) {
  return ListJsonFrameFiles(dir, "a folder of OpenPose JSON files");
}

OpenPoseFormatGuess DetectOpenPoseFormat(const std::vector<DetectionFrame>& frames, const std::string& where) {
  // Test 1 (feet): log of (|k11-k24| + |k14-k21|) / (|k16-k24| + |k15-k21|):
  // BODY_25's ankles (11, 14) or BODY_25B's ankles (16, 15) next to the heels.
  // Test 2 (midpoints), when no person has those six keypoints: each of
  // |k1 - mid(k2,k5)| and |k8 - mid(k9,k12)| over the box diagonal.
  std::vector<double> feet, midpoints;
  for (const DetectionFrame& f : frames)
    for (const PersonDetection& p : f.people) {
      if (static_cast<int>(p.kp.size()) != 3 * kOpenPoseKeypoints) continue;
      const float* k = p.kp.data();
      auto present = [k](std::initializer_list<int> ids) {
        for (int i : ids)
          if (!KeypointPresent(k, i)) return false;
        return true;
      };
      auto dist = [k](int a, int b) { return std::hypot(k[3 * a] - k[3 * b], k[3 * a + 1] - k[3 * b + 1]); };
      if (present({11, 14, 15, 16, 21, 24})) {
        const double num = dist(11, 24) + dist(14, 21), den = dist(16, 24) + dist(15, 21);
        if (num > 0 && den > 0) feet.push_back(std::log(num / den));
      }
      const Box box = PersonBox(p.kp);
      const double diag = std::hypot(box.x1 - box.x0, box.y1 - box.y0);
      if (diag <= 0) continue;
      auto off_mid = [k](int m, int a, int b) {
        return std::hypot(k[3 * m] - 0.5 * (k[3 * a] + k[3 * b]), k[3 * m + 1] - 0.5 * (k[3 * a + 1] + k[3 * b + 1]));
      };
      if (present({1, 2, 5})) midpoints.push_back(off_mid(1, 2, 5) / diag);
      if (present({8, 9, 12})) midpoints.push_back(off_mid(8, 9, 12) / diag);
    }
  OpenPoseFormatGuess g;
  if (!feet.empty()) {
    g.test = "feet";
    g.people_tested = static_cast<int>(feet.size());
    g.statistic = Median(feet);
    g.format = g.statistic < 0 ? KeypointFormat::kBody25 : KeypointFormat::kBody25B;
    return g;
  }
  TRIPOSE_CHECK(!midpoints.empty(), where << ": cannot tell BODY_25 from BODY_25B (no person has the keypoints "
                                             "either test needs); pass the format (--format body25|body25b)");
  g.test = "midpoints";
  g.people_tested = static_cast<int>(midpoints.size());
  g.statistic = Median(midpoints);
  g.format = g.statistic < kBody25ResidualThreshold ? KeypointFormat::kBody25 : KeypointFormat::kBody25B;
  return g;
}

KeypointTrack ReadOpenPose(const std::string& dir, const OpenPoseOptions& options) {
  options.Check();
  std::vector<DetectionFrame> frames;
  const auto files = ListOpenPoseFiles(dir);
  const int64_t total = static_cast<int64_t>(files.size());
  for (const auto& [path, number] : files) {
    DetectionFrame f;
    f.frame_number = number;
    f.people = ParseOpenPoseJson(ReadFile(path), path);
    frames.push_back(std::move(f));
    if (options.progress) options.progress(static_cast<int64_t>(frames.size()), total);
  }
  // One layout per folder: 25 keypoints (BODY_25 / BODY_25B, told apart
  // by DetectOpenPoseFormat) or BlazePose's 33.
  size_t numbers = 0;
  for (const DetectionFrame& f : frames)
    for (const PersonDetection& p : f.people) {
      TRIPOSE_CHECK(numbers == 0 || p.kp.size() == numbers,
                    dir << ": frame " << f.frame_number << " has a person with " << p.kp.size() / 3
                        << " keypoints, earlier ones had " << numbers / 3 << " (one detector per folder)");
      numbers = p.kp.size();
    }
  const bool blaze = numbers == 3 * kBlazePoseKeypoints;
  KeypointFormat format = KeypointFormat::kBody25B;
  if (options.format == "auto") {
    format = blaze ? KeypointFormat::kBlazePose33 : DetectOpenPoseFormat(frames, dir).format;
  } else {
    format = KeypointFormatFromName(options.format, dir);
  }
  TRIPOSE_CHECK(numbers == 0 || static_cast<size_t>(3 * KeypointCount(format)) == numbers,
                dir << ": --format " << KeypointFormatName(format) << " has " << KeypointCount(format)
                    << " keypoints, the files have " << numbers / 3);
  KeypointTrack track = SelectMainPerson(frames, format, options.select, dir);
  track.detections = std::move(frames);
  return track;
}

}  // namespace tripose
