#include "tripose/io/mmpose.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <numeric>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose {

namespace {

constexpr int64_t kMaxFrames = 10000000;
constexpr int64_t kMaxFrameId = 1000000000000000LL;  // 1e15, as image_id in coco.cc
constexpr int kWholeBodyKeypoints = 133;             // COCO-WholeBody: the first 17 are COCO-17

// The keypoint count of a document, fixed by its first instance.
struct Layout {
  std::string format;  // the caller's: auto | coco17 | halpe26
  int64_t count = -1;  // keypoints per instance in the file, -1 before the first
  KeypointFormat resolved = KeypointFormat::kCoco17;
  int64_t people = 0;  // instances read
};


// File name without folder and extension: the frame number of a layout-1 file.
std::string Stem(const std::string& path) { return std::filesystem::path(BaseName(path)).stem().string(); }

constexpr const char* kExpected = "17 (coco17), 26 (halpe26) or 133 (coco133, COCO-WholeBody)";

void Resolve(Layout* layout, int64_t count, const std::string& w) {
  if (layout->format == "auto") {
    TRIPOSE_CHECK(count == 17 || count == 26 || count == kWholeBodyKeypoints,
                  w << ": field 'keypoints' has " << count << " keypoints, expected " << kExpected);
    layout->resolved = count == 26                    ? KeypointFormat::kHalpe26
                       : count == kWholeBodyKeypoints ? KeypointFormat::kCocoWholeBody133
                                                      : KeypointFormat::kCoco17;
  } else if (layout->resolved == KeypointFormat::kCoco17) {
    TRIPOSE_CHECK(count == 17 || count == kWholeBodyKeypoints,
                  w << ": field 'keypoints' has " << count
                    << " keypoints, format coco17 takes 17 (COCO-17) or 133 (COCO-WholeBody's body)");
  } else if (layout->resolved == KeypointFormat::kCocoWholeBody133) {
    TRIPOSE_CHECK(count == kWholeBodyKeypoints,
                  w << ": field 'keypoints' has " << count << " keypoints, format coco133 takes 133");
  } else {
    TRIPOSE_CHECK(count == 26, w << ": field 'keypoints' has " << count << " keypoints, format halpe26 takes 26");
  }
  layout->count = count;
}

// The value of a number field; `field()` names it, and is only called for
// the message (it runs once per keypoint coordinate otherwise).
template <class Field>
double FiniteNumber(const Json& v, const std::string& w, Field field) {
  TRIPOSE_CHECK(v.is_number(), w << ": " << field() << " is not a number");
  const double x = v.get<double>();
  TRIPOSE_CHECK(std::isfinite(x) && std::abs(x) < 1e9, w << ": " << field() << " is not a finite number below 1e9");
  return x;
}

PersonDetection ParseInstance(const Json& e, const std::string& w, Layout* layout) {
  TRIPOSE_CHECK(e.is_object(), w << ": expected an instance {keypoints, keypoint_scores, bbox, bbox_score}");
  const Json& kps = RequireField(e, "keypoints", w);
  TRIPOSE_CHECK(kps.is_array() && !kps.empty(), w << ": field 'keypoints' must be a non-empty list of [x, y]");
  const int64_t count = static_cast<int64_t>(kps.size());
  if (layout->count < 0) Resolve(layout, count, w);
  TRIPOSE_CHECK(count == layout->count,
                w << ": field 'keypoints' has " << count << " keypoints, but earlier instances have " << layout->count);
  const Json& scores = RequireField(e, "keypoint_scores", w);
  TRIPOSE_CHECK(scores.is_array(), w << ": field 'keypoint_scores' must be a list of numbers");
  TRIPOSE_CHECK(scores.size() == kps.size(), w << ": field 'keypoint_scores' has " << scores.size()
                                               << " scores, but 'keypoints' has " << kps.size());
  const int keep = KeypointCount(layout->resolved);
  PersonDetection d;
  d.kp.resize(3 * static_cast<size_t>(keep));
  for (int64_t i = 0; i < count; ++i) {
    const Json& p = kps[i];
    auto field = [i](const char* what) { return "field 'keypoints[" + std::to_string(i) + "]' " + what; };
    TRIPOSE_CHECK(p.is_array() && p.size() == 2,
                  w << ": field 'keypoints[" << i << "]' must be [x, y] (2 numbers), got " << p.dump().substr(0, 40));
    const double x = FiniteNumber(p[0], w, [&] { return field("x"); });
    const double y = FiniteNumber(p[1], w, [&] { return field("y"); });
    const double s = FiniteNumber(scores[i], w, [i] { return "field 'keypoint_scores[" + std::to_string(i) + "]'"; });
    if (i >= keep) continue;  // COCO-WholeBody past the body
    d.kp[3 * i] = static_cast<float>(x);
    d.kp[3 * i + 1] = static_cast<float>(y);
    d.kp[3 * i + 2] = static_cast<float>(s);
  }
  if (auto it = e.find("bbox"); it != e.end()) {
    // split_instances writes the box as a one-element tuple: [[x1, y1, x2, y2]].
    const Json* b = &*it;
    if (b->is_array() && b->size() == 1 && (*b)[0].is_array()) b = &(*b)[0];
    TRIPOSE_CHECK(b->is_array() && b->size() == 4,
                  w << ": field 'bbox' must be [[x1, y1, x2, y2]] or [x1, y1, x2, y2]");
    for (size_t i = 0; i < 4; ++i) FiniteNumber((*b)[i], w, [i] { return "field 'bbox' value " + std::to_string(i); });
  }
  if (auto it = e.find("bbox_score"); it != e.end()) {
    const Json* v = &*it;
    if (v->is_array() && v->size() == 1) v = &(*v)[0];
    d.score = FiniteNumber(*v, w, [] { return std::string("field 'bbox_score'"); });
  }
  if (auto it = e.find("track_id"); it != e.end()) {
    const Json* v = &*it;
    if (v->is_array() && v->size() == 1) v = &(*v)[0];
    TRIPOSE_CHECK(v->is_number(), w << ": field 'track_id' must be an integer");
    const double x = v->get<double>();
    TRIPOSE_CHECK(std::isfinite(x) && x == std::floor(x) && std::abs(x) < 1e15,
                  w << ": field 'track_id' must be an integer below 1e15, got " << v->dump());
    if (x >= 0) d.source_id = static_cast<int64_t>(x);
  }
  ++layout->people;
  return d;
}

// A list of instances (one image or frame); `where` names it.
std::vector<PersonDetection> ParseInstances(const Json& list, const std::string& where, Layout* layout) {
  TRIPOSE_CHECK(list.is_array(), where << ": expected a list of instances [{keypoints, keypoint_scores, ...}, ...]");
  std::vector<PersonDetection> people;
  people.reserve(list.size());
  for (size_t i = 0; i < list.size(); ++i)
    people.push_back(ParseInstance(list[i], where + " instance " + std::to_string(i), layout));
  return people;
}

// True when the first entry of a list is a frame {frame_id, instances}
// rather than an instance.
bool IsFrameList(const Json& list) {
  if (!list.is_array() || list.empty() || !list[0].is_object()) return false;
  return list[0].contains("instances") || list[0].contains("frame_id");
}

// Layout 2's instance_info or layout 3: [{"frame_id": n, "instances": [...]}, ...].
std::vector<DetectionFrame> ParseFrames(const Json& list, const std::string& where, Layout* layout) {
  TRIPOSE_CHECK(static_cast<int64_t>(list.size()) <= kMaxFrames,
                where << ": " << list.size() << " frames, more than the " << kMaxFrames << " a file may hold");
  std::vector<DetectionFrame> frames;
  std::vector<size_t> entry;  // frame -> its entry, for the duplicate message
  frames.reserve(list.size());
  for (size_t i = 0; i < list.size(); ++i) {
    const Json& f = list[i];
    std::string w = where + " entry " + std::to_string(i);
    TRIPOSE_CHECK(f.is_object(), w << ": expected a frame {frame_id, instances}");
    const Json& id = RequireField(f, "frame_id", w);
    TRIPOSE_CHECK(id.is_number_integer(),
                  w << ": field 'frame_id' must be an integer, got " << id.dump().substr(0, 40));
    TRIPOSE_CHECK(id.is_number_unsigned() ? id.get<uint64_t>() < static_cast<uint64_t>(kMaxFrameId)
                                          : id.get<int64_t>() >= 0 && id.get<int64_t>() < kMaxFrameId,
                  w << ": field 'frame_id' must be in [0, 1e15), got " << id.dump());
    DetectionFrame frame;
    frame.frame_number = id.get<int64_t>();
    w += " (frame_id " + std::to_string(frame.frame_number) + ")";
    const Json& instances = RequireField(f, "instances", w);
    TRIPOSE_CHECK(instances.is_array(), w << ": field 'instances' must be a list of instances");
    frame.people = ParseInstances(instances, w, layout);
    frames.push_back(std::move(frame));
    entry.push_back(i);
  }
  std::vector<size_t> order(frames.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return frames[a].frame_number < frames[b].frame_number; });
  std::vector<DetectionFrame> sorted;
  sorted.reserve(frames.size());
  for (size_t k = 0; k < order.size(); ++k) {
    if (k > 0)
      TRIPOSE_CHECK(frames[order[k]].frame_number != frames[order[k - 1]].frame_number,
                    where << " entry " << entry[order[k]] << ": field 'frame_id' " << frames[order[k]].frame_number
                          << " repeats entry " << entry[order[k - 1]]);
    sorted.push_back(std::move(frames[order[k]]));
  }
  return sorted;
}

void CheckFormatName(Layout* layout, const std::string& name) {
  if (layout->format == "auto") return;
  const KeypointFormat f = KeypointFormatFromName(layout->format, name);
  TRIPOSE_CHECK(f == KeypointFormat::kCoco17 || f == KeypointFormat::kHalpe26 || f == KeypointFormat::kCocoWholeBody133,
                name << ": format " << layout->format
                     << " is not read here (expected auto, coco17, halpe26 or coco133)");
  layout->format = KeypointFormatName(f);
  layout->resolved = f;
}

}  // namespace

ParsedResults ParseMmposeJson(const Json& doc, const std::string& name, const std::string& format) {
  Layout layout;
  layout.format = format;
  CheckFormatName(&layout, name);
  const Json* list = &doc;
  std::string where = name;
  int64_t meta_keypoints = -1;
  if (doc.is_object()) {
    if (auto it = doc.find("meta_info"); it != doc.end() && !it->is_null()) {
      TRIPOSE_CHECK(it->is_object(), name << ": field 'meta_info' must be an object (the dataset meta)");
      if (auto n = it->find("num_keypoints"); n != it->end() && !n->is_null()) {
        TRIPOSE_CHECK(n->is_number_integer() && n->get<int64_t>() > 0,
                      name << ": field 'meta_info.num_keypoints' must be a positive integer");
        meta_keypoints = n->get<int64_t>();
      }
    }
    list = &RequireField(doc, "instance_info", name);
    TRIPOSE_CHECK(list->is_array(), name << ": field 'instance_info' must be a list of frames {frame_id, instances}");
    where = name + " instance_info";
  } else {
    TRIPOSE_CHECK(doc.is_array(), name << ": expected MMPose predictions: a list of instances or of frames "
                                          "{frame_id, instances}, or an object with 'instance_info'");
  }
  TRIPOSE_CHECK(!list->empty(), where << ": empty list: no frames or instances in the file");
  ParsedResults out;
  if (IsFrameList(*list)) {
    out.frames = ParseFrames(*list, where, &layout);
  } else {
    DetectionFrame frame;
    frame.frame_number = FrameNumbersFromNames({Stem(name)}, name)[0];
    frame.people = ParseInstances(*list, where, &layout);
    out.frames.push_back(std::move(frame));
  }
  TRIPOSE_CHECK(layout.people > 0, name << ": no person detections in the file (every frame's instance list is empty)");
  TRIPOSE_CHECK(meta_keypoints < 0 || meta_keypoints == layout.count,
                name << ": field 'meta_info.num_keypoints' is " << meta_keypoints << ", but the instances have "
                     << layout.count << " keypoints");
  out.format = layout.resolved;
  return out;
}

namespace {

// Layout 1: a folder of per-image files, one frame each.
ParsedResults ReadMmposeFolder(const std::string& dir, const std::string& format) {
  Layout layout;
  layout.format = format;
  CheckFormatName(&layout, dir);
  const std::vector<std::pair<std::string, int64_t>> files = ListJsonFrameFiles(dir, "a folder of MMPose JSON files");
  ParsedResults out;
  for (const auto& [path, number] : files) {
    const Json doc = ReadJsonFile(path);
    TRIPOSE_CHECK(doc.is_array() && !IsFrameList(doc),
                  path << ": expected a per-image list of instances (MMPoseInferencer pred_out_dir); a video's "
                          "frames or a demo's {meta_info, instance_info} file is read on its own, not as a folder");
    DetectionFrame frame;
    frame.frame_number = number;
    frame.people = ParseInstances(doc, path, &layout);
    out.frames.push_back(std::move(frame));
  }
  TRIPOSE_CHECK(layout.people > 0,
                dir << ": no person detections in the folder's files (every instance list is empty)");
  out.format = layout.resolved;
  return out;
}

}  // namespace

KeypointTrack ReadMmpose(const std::string& path, const KeypointResultsOptions& options) {
  options.Check();
  std::error_code ec;
  ParsedResults r = std::filesystem::is_directory(path, ec) ? ReadMmposeFolder(path, options.format)
                                                            : ParseMmposeJson(ReadJsonFile(path), path, options.format);
  KeypointTrack track = SelectMainPerson(r.frames, r.format, options.select, path);
  track.detections = std::move(r.frames);
  return track;
}

}  // namespace tripose
