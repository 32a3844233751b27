#include "tripose/io/coco.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "tripose/core/error.h"

namespace tripose {

namespace {

std::string StripExtension(const std::string& s) {
  const size_t dot = s.rfind('.');
  const size_t slash = s.find_last_of("/\\");
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash) || s.size() - dot > 6) return s;
  return s.substr(0, dot);
}

std::string FormatList(const std::vector<KeypointFormat>& formats) {
  std::ostringstream os;
  for (size_t i = 0; i < formats.size(); ++i) {
    if (i) os << (i + 1 == formats.size() ? " or " : ", ");
    os << KeypointCount(formats[i]) << " (" << KeypointFormatName(formats[i]) << ")";
  }
  return os.str();
}

}  // namespace

void KeypointResultsOptions::Check() const {
  TRIPOSE_CHECK(format == "auto" || format == "coco17" || format == "halpe26",
                "keypoint results: --format must be auto, coco17 or halpe26, got '" << format << "'");
  select.Check();
}

ParsedResults ParseKeypointResults(const Json& doc, const std::string& name, const std::vector<KeypointFormat>& allowed,
                                   const std::string& format) {
  const Json* list = &doc;
  if (doc.is_object()) {
    TRIPOSE_CHECK(doc.contains("annotations"),
                  name << ": expected a list of keypoint results (or an object with 'annotations')");
    list = &doc["annotations"];
  }
  TRIPOSE_CHECK(list->is_array(), name << ": expected a list of keypoint results [{image_id, keypoints, score}, ...]");
  int k = -1;
  if (format != "auto") {
    const KeypointFormat f = KeypointFormatFromName(format, name);
    TRIPOSE_CHECK(std::find(allowed.begin(), allowed.end(), f) != allowed.end(),
                  name << ": format " << format << " is not read here (expected " << FormatList(allowed) << ")");
    k = KeypointCount(f);
  }
  // image id -> people; ids are either all integers or all strings.
  std::map<int64_t, std::vector<PersonDetection>> by_int;
  std::map<std::string, std::vector<PersonDetection>> by_string;
  size_t used = 0;
  for (size_t i = 0; i < list->size(); ++i) {
    const Json& e = (*list)[i];
    const std::string w = name + " entry " + std::to_string(i);
    TRIPOSE_CHECK(e.is_object(), w << ": expected an object {image_id, keypoints, score}");
    if (e.contains("category_id")) {
      TRIPOSE_CHECK(e["category_id"].is_number_integer(), w << ": category_id must be an integer");
      if (e["category_id"].get<int64_t>() != 1) continue;
    }
    const Json& id = RequireField(e, "image_id", w);
    TRIPOSE_CHECK(id.is_number_integer() || id.is_string(), w << ": image_id must be an integer or a string");
    TRIPOSE_CHECK(!id.is_number_unsigned() || id.get<uint64_t>() < 1000000000000000ULL,
                  w << ": image_id must be in [0, 1e15), got " << id.dump());
    const Json& kps = RequireField(e, "keypoints", w);
    TRIPOSE_CHECK(kps.is_array(), w << ": keypoints must be a list of numbers");
    TRIPOSE_CHECK(kps.size() % 3 == 0 && !kps.empty(),
                  w << ": keypoints has " << kps.size() << " numbers, not a multiple of 3 (x, y, confidence)");
    const int count = static_cast<int>(kps.size() / 3);
    if (k < 0) {
      bool known = false;
      for (KeypointFormat f : allowed) known = known || KeypointCount(f) == count;
      TRIPOSE_CHECK(known, w << ": " << count << " keypoints, expected " << FormatList(allowed));
      k = count;
    }
    TRIPOSE_CHECK(count == k, w << ": " << count << " keypoints, but earlier entries have " << k);
    PersonDetection d;
    d.kp.resize(kps.size());
    for (size_t v = 0; v < kps.size(); ++v) {
      TRIPOSE_CHECK(kps[v].is_number(), w << ": keypoints[" << v << "] is not a number");
      const double x = kps[v].get<double>();
      TRIPOSE_CHECK(std::isfinite(x) && std::abs(x) < 1e9,
                    w << ": keypoints[" << v << "] is not a finite number below 1e9");
      d.kp[v] = static_cast<float>(x);
    }
    if (e.contains("score")) {
      TRIPOSE_CHECK(e["score"].is_number(), w << ": score must be a number");
      d.score = e["score"].get<double>();
    }
    if (e.contains("idx")) {  // AlphaPose's track id: a number or [number]
      const Json* v = &e["idx"];
      if (v->is_array() && !v->empty()) v = &(*v)[0];
      if (v->is_number()) {
        const double x = v->get<double>();
        if (std::isfinite(x) && x >= 0 && x < 1e15 && x == std::floor(x)) d.source_id = static_cast<int64_t>(x);
      }
    }
    ++used;
    if (id.is_number_integer()) {
      TRIPOSE_CHECK(by_string.empty(), w << ": image_id mixes integers and strings");
      const int64_t n = id.get<int64_t>();
      TRIPOSE_CHECK(n >= 0 && n < 1000000000000000LL, w << ": image_id must be in [0, 1e15), got " << id.dump());
      by_int[n].push_back(std::move(d));
    } else {
      TRIPOSE_CHECK(by_int.empty(), w << ": image_id mixes integers and strings");
      by_string[id.get<std::string>()].push_back(std::move(d));
    }
  }
  TRIPOSE_CHECK(used > 0, name << ": no person detections in the file");
  ParsedResults out;
  for (KeypointFormat f : allowed)
    if (KeypointCount(f) == k) out.format = f;
  if (format != "auto") out.format = KeypointFormatFromName(format, name);
  if (!by_int.empty()) {
    for (auto& [n, people] : by_int) out.frames.push_back({n, std::move(people)});
  } else {
    std::vector<std::string> ids;
    for (const auto& kv : by_string) ids.push_back(StripExtension(kv.first));
    const std::vector<int64_t> numbers = FrameNumbersFromNames(ids, name + " image_id");
    size_t i = 0;
    for (auto& kv : by_string) out.frames.push_back({numbers[i++], std::move(kv.second)});
    std::sort(out.frames.begin(), out.frames.end(),
              [](const DetectionFrame& a, const DetectionFrame& b) { return a.frame_number < b.frame_number; });
  }
  return out;
}

KeypointTrack ReadCocoResults(const std::string& path, const KeypointResultsOptions& options) {
  options.Check();
  TRIPOSE_CHECK(options.format == "auto" || options.format == "coco17",
                path << ": COCO keypoint results are COCO-17 (--format coco17), got '" << options.format << "'");
  ParsedResults r = ParseKeypointResults(ReadJsonFile(path), path, {KeypointFormat::kCoco17}, options.format);
  KeypointTrack track = SelectMainPerson(r.frames, r.format, options.select, path);
  track.detections = std::move(r.frames);
  return track;
}

}  // namespace tripose
