#include "tripose/io/detections.h"

#include <algorithm>
#include <cmath>
#include <cctype>
#include <filesystem>
#include <numeric>
#include <iomanip>
#include <limits>
#include <set>
#include <sstream>

#include "tripose/core/error.h"

namespace tripose {

void PersonSelectOptions::Check() const {
  TRIPOSE_CHECK(std::isfinite(continuity) && continuity >= 0,
                "person selection: continuity must be >= 0, got " << continuity);
  TRIPOSE_CHECK(max_gap >= 0, "person selection: max_gap must be >= 0 frames, got " << max_gap);
  TRIPOSE_CHECK(std::isfinite(min_confidence) && min_confidence >= 0 && min_confidence < 1,
                "person selection: min_confidence must be in [0, 1), got " << min_confidence);
}

std::string TrackStats::BriefReport() const {
  std::ostringstream os;
  os << frames << " frames, person in " << frames_with_person << ", several people in " << multi_person_frames
     << ", jumps " << jumps << ", joints present " << std::fixed << std::setprecision(1) << 100.0 * joints_present
     << "%, mean confidence " << std::setprecision(3) << mean_confidence;
  return os.str();
}

Box PersonBox(const std::vector<float>& kp, float min_confidence) {
  Box b;
  const int k = static_cast<int>(kp.size() / 3);
  for (int i = 0; i < k; ++i) {
    if (!KeypointPresent(kp.data(), i, min_confidence)) continue;
    const double x = kp[3 * i], y = kp[3 * i + 1];
    if (!b.valid) {
      b.x0 = b.x1 = x;
      b.y0 = b.y1 = y;
      b.valid = true;
    } else {
      b.x0 = std::min(b.x0, x);
      b.x1 = std::max(b.x1, x);
      b.y0 = std::min(b.y0, y);
      b.y1 = std::max(b.y1, y);
    }
  }
  return b;
}

double BoxIoU(const Box& a, const Box& b) {
  if (!a.valid || !b.valid) return 0.0;
  const double w = std::min(a.x1, b.x1) - std::max(a.x0, b.x0);
  const double h = std::min(a.y1, b.y1) - std::max(a.y0, b.y0);
  if (w <= 0 || h <= 0) return 0.0;
  const double inter = w * h;
  const double uni = a.Area() + b.Area() - inter;
  return uni > 0 ? inter / uni : 0.0;
}

KeypointTrack SelectMainPerson(const std::vector<DetectionFrame>& frames, KeypointFormat format,
                               const PersonSelectOptions& options, const std::string& source) {
  options.Check();
  const int k = KeypointCount(format);
  KeypointTrack track;
  track.source = source;
  track.format = format;
  track.kp2d_px = JointArray(static_cast<int64_t>(frames.size()));
  track.kp_full_px = JointArray(static_cast<int64_t>(frames.size()), k, 3, std::numeric_limits<float>::quiet_NaN());
  for (int64_t r = 0; r < track.kp_full_px.frames; ++r)
    for (int i = 0; i < k; ++i) track.kp_full_px(r, i, 2) = 0.f;
  Box previous;
  int64_t previous_frame = 0;
  bool have_previous = false;
  int64_t present = 0;
  double confidence_sum = 0.0;
  for (size_t r = 0; r < frames.size(); ++r) {
    const DetectionFrame& frame = frames[r];
    TRIPOSE_CHECK(r == 0 || frame.frame_number > frames[r - 1].frame_number,
                  source << ": frame numbers must increase (frame " << frame.frame_number << " after "
                         << frames[r - 1].frame_number << ")");
    track.frame_numbers.push_back(frame.frame_number);
    const bool continuity = have_previous && frame.frame_number - previous_frame <= options.max_gap;
    int best = -1;
    double best_score = -1.0;
    Box best_box;
    int candidates = 0;
    for (size_t p = 0; p < frame.people.size(); ++p) {
      const std::vector<float>& kp = frame.people[p].kp;
      TRIPOSE_CHECK(static_cast<int>(kp.size()) == 3 * k, source << ": frame " << frame.frame_number << " person " << p
                                                                 << " has " << kp.size() / 3 << " keypoints, "
                                                                 << KeypointFormatName(format) << " has " << k);
      const Box box = PersonBox(kp, options.min_confidence);
      if (!box.valid) continue;
      ++candidates;
      double conf = 0.0;
      for (int i = 0; i < k; ++i)
        if (KeypointPresent(kp.data(), i, options.min_confidence)) conf += kp[3 * i + 2];
      conf /= k;
      double score = box.Area() * conf;
      if (continuity) score *= 1.0 + options.continuity * BoxIoU(box, previous);
      if (score > best_score) {
        best_score = score;
        best = static_cast<int>(p);
        best_box = box;
      }
    }
    if (candidates > 1) ++track.stats.multi_person_frames;
    float* out = track.kp2d_px.at(static_cast<int64_t>(r), 0);
    if (best < 0) {
      for (int j = 0; j < kNumJoints; ++j) {
        out[3 * j] = out[3 * j + 1] = std::numeric_limits<float>::quiet_NaN();
        out[3 * j + 2] = 0.f;
      }
      continue;
    }
    MapToH36m(format, frame.people[best].kp.data(), out, options.min_confidence);
    for (int i = 0; i < k; ++i)
      if (KeypointPresent(frame.people[best].kp.data(), i, options.min_confidence)) {
        float* q = track.kp_full_px.at(static_cast<int64_t>(r), i);
        const float* src = frame.people[best].kp.data() + 3 * i;
        q[0] = src[0];
        q[1] = src[1];
        q[2] = std::clamp(src[2], 0.f, 1.f);
      }
    ++track.stats.frames_with_person;
    if (continuity && BoxIoU(best_box, previous) < 0.1) ++track.stats.jumps;
    previous = best_box;
    previous_frame = frame.frame_number;
    have_previous = true;
    for (int j = 0; j < kNumJoints; ++j)
      if (out[3 * j + 2] > 0.f) {
        ++present;
        confidence_sum += out[3 * j + 2];
      }
  }
  track.stats.frames = static_cast<int64_t>(frames.size());
  track.stats.joints_present =
      frames.empty() ? 0.0 : static_cast<double>(present) / (static_cast<double>(frames.size()) * kNumJoints);
  track.stats.mean_confidence = present ? confidence_sum / static_cast<double>(present) : 0.0;
  return track;
}

namespace {

// Groups of decimal digits in a name; `overflow` is set when one is too long.
std::vector<int64_t> DigitGroups(const std::string& name, bool* overflow) {
  std::vector<int64_t> groups;
  size_t i = 0;
  while (i < name.size()) {
    if (!std::isdigit(static_cast<unsigned char>(name[i]))) {
      ++i;
      continue;
    }
    size_t j = i;
    while (j < name.size() && std::isdigit(static_cast<unsigned char>(name[j]))) ++j;
    std::string digits = name.substr(i, j - i);
    const size_t nz = digits.find_first_not_of('0');
    digits = nz == std::string::npos ? "0" : digits.substr(nz);
    if (digits.size() > 15) {
      *overflow = true;
      groups.push_back(0);
    } else {
      groups.push_back(std::stoll(digits));
    }
    i = j;
  }
  return groups;
}

}  // namespace

std::vector<int64_t> FrameNumbersFromNames(const std::vector<std::string>& names, const std::string& where) {
  std::vector<std::vector<int64_t>> groups;
  for (const std::string& n : names) {
    bool overflow = false;
    groups.push_back(DigitGroups(n, &overflow));
    TRIPOSE_CHECK(!overflow, where << ": frame number in '" << n << "' has more than 15 digits");
  }
  std::vector<int64_t> out;
  if (names.empty()) return out;
  if (names.size() == 1) {
    out.push_back(groups[0].empty() ? 0 : groups[0].back());
    return out;
  }
  for (size_t i = 0; i < names.size(); ++i)
    TRIPOSE_CHECK(!groups[i].empty(), where << ": '" << names[i] << "' has no frame number (no digits in the name)");
  const size_t g = groups[0].size();
  bool same_count = true;
  for (const auto& v : groups) same_count = same_count && v.size() == g;
  auto distinct = [&](auto pick) {
    std::set<int64_t> seen;
    for (const auto& v : groups)
      if (!seen.insert(pick(v)).second) return false;
    return true;
  };
  if (same_count) {
    for (size_t pos = g; pos-- > 0;) {
      if (distinct([pos](const std::vector<int64_t>& v) { return v[pos]; })) {
        for (const auto& v : groups) out.push_back(v[pos]);
        return out;
      }
    }
  } else if (distinct([](const std::vector<int64_t>& v) { return v.back(); })) {
    for (const auto& v : groups) out.push_back(v.back());
    return out;
  }
  // Name the first two names that share a frame number (last group).
  for (size_t i = 0; i < names.size(); ++i)
    for (size_t j = i + 1; j < names.size(); ++j)
      if (groups[i].back() == groups[j].back())
        TRIPOSE_FAIL(where << ": cannot tell frame numbers apart in the names '" << names[i] << "' and '" << names[j]
                           << "'");
  TRIPOSE_FAIL(where << ": cannot tell frame numbers from the names (no digit group differs between all of them)");
}

std::vector<std::pair<std::string, int64_t>> ListJsonFrameFiles(const std::string& dir, const std::string& what) {
  namespace fs = std::filesystem;
  constexpr int64_t kMaxFiles = 10000000;
  std::error_code ec;
  TRIPOSE_CHECK(fs::is_directory(dir, ec), dir << ": not " << what);
  std::vector<std::string> names;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    std::string e = it->path().extension().string();
    std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
    if (e != ".json") continue;
    names.push_back(it->path().filename().string());
    TRIPOSE_CHECK(static_cast<int64_t>(names.size()) <= kMaxFiles,
                  dir << ": more than " << kMaxFiles << " .json files (frames) in the folder");
  }
  TRIPOSE_CHECK(!ec, dir << ": cannot list the folder (" << ec.message() << ")");
  TRIPOSE_CHECK(!names.empty(), dir << ": no .json files in the folder");
  std::sort(names.begin(), names.end());
  std::vector<std::string> stems;
  for (const std::string& n : names) stems.push_back(n.substr(0, n.size() - 5));
  const std::vector<int64_t> numbers = FrameNumbersFromNames(stems, dir);
  std::vector<size_t> order(names.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return numbers[a] < numbers[b]; });
  std::vector<std::pair<std::string, int64_t>> out;
  for (size_t i : order) out.emplace_back((fs::path(dir) / names[i]).string(), numbers[i]);
  return out;
}

}  // namespace tripose
