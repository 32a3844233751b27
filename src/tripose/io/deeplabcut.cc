#include "tripose/io/deeplabcut.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/io/keypoint_formats.h"

namespace tripose {

namespace {

constexpr double kMaxAbs = 1e9;
constexpr int64_t kMaxRows = 10000000;

std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> cells;
  std::string cur;
  bool quoted = false;
  for (char c : line) {
    if (c == '"') {
      quoted = !quoted;
    } else if (c == ',' && !quoted) {
      cells.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur.push_back(c);
    }
  }
  cells.push_back(cur);
  return cells;
}

std::string Normalised(const std::string& name) {
  std::string n;
  for (unsigned char c : name)
    if (std::isalnum(c)) n.push_back(static_cast<char>(std::tolower(c)));
  if (n.rfind("left", 0) == 0) n = "l" + n.substr(4);
  if (n.rfind("right", 0) == 0) n = "r" + n.substr(5);
  return n;
}

bool ParseNumber(const std::string& s, double* v) {
  if (s.empty()) return false;
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return end != s.c_str() && *end == '\0';
}

}  // namespace

DeepLabCutCsv ParseDeepLabCutCsv(const std::string& text, const std::string& name) {
  DeepLabCutCsv out;
  std::vector<std::vector<std::string>> header;
  std::vector<std::string> individuals_row, bodyparts_row, coords_row;
  std::istringstream in(text);
  std::string line;
  int64_t line_no = 0;
  // Header rows until "coords".
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line == "\r") continue;
    std::vector<std::string> cells = SplitCsvLine(line);
    const std::string key = Normalised(cells[0]);
    if (key == "scorer") continue;
    if (key == "individuals") individuals_row = cells;
    else if (key == "bodyparts") bodyparts_row = cells;
    else if (key == "coords") {
      coords_row = cells;
      break;
    } else {
      TRIPOSE_FAIL(name << ": line " << line_no << ": not a DeepLabCut CSV header row ('" << cells[0].substr(0, 40)
                        << "'; expected scorer, individuals, bodyparts, coords)");
    }
  }
  TRIPOSE_CHECK(!bodyparts_row.empty() && !coords_row.empty(),
                name << ": not a DeepLabCut CSV (no bodyparts and coords header rows)");
  const size_t width = coords_row.size();
  TRIPOSE_CHECK(bodyparts_row.size() == width && (individuals_row.empty() || individuals_row.size() == width),
                name << ": DeepLabCut header rows of different lengths (" << bodyparts_row.size() << ", "
                     << coords_row.size() << (individuals_row.empty() ? "" : ", " + std::to_string(individuals_row.size()))
                     << ")");
  size_t index_width = 1;
  while (index_width < width && coords_row[index_width] != "x") ++index_width;
  TRIPOSE_CHECK(index_width < width, name << ": the coords row has no 'x'");
  out.has_likelihood = index_width + 2 < width && coords_row[index_width + 2] == "likelihood";
  const size_t group = out.has_likelihood ? 3 : 2;
  TRIPOSE_CHECK((width - index_width) % group == 0,
                name << ": " << width - index_width << " data columns are not groups of " << group << " (x, y"
                     << (out.has_likelihood ? ", likelihood" : "") << ")");
  // Per column group: the individual and the COCO-17 joint (-1: ignored).
  const std::vector<std::string>& coco = KeypointNames(KeypointFormat::kCoco17);
  std::map<std::string, int> joint_of;
  for (size_t j = 0; j < coco.size(); ++j) joint_of[Normalised(coco[j])] = static_cast<int>(j);
  std::vector<int> group_person, group_joint;
  std::set<std::string> ignored;
  std::map<std::string, int> person_index;
  for (size_t c = index_width; c < width; c += group) {
    TRIPOSE_CHECK(coords_row[c] == "x" && coords_row[c + 1] == "y" &&
                      (!out.has_likelihood || coords_row[c + 2] == "likelihood"),
                  name << ": coords columns " << c + 1 << "-" << c + group << " are not x, y"
                       << (out.has_likelihood ? ", likelihood" : ""));
    const std::string ind = individuals_row.empty() ? "" : individuals_row[c];
    const std::string part = bodyparts_row[c];
    int person = -1;
    if (Normalised(ind) != "single") {
      auto [it, added] = person_index.emplace(ind, static_cast<int>(person_index.size()));
      if (added) out.individuals.push_back(ind);
      person = it->second;
    }
    const auto jt = joint_of.find(Normalised(part));
    const int joint = jt == joint_of.end() ? -1 : jt->second;
    if (joint < 0 || person < 0) ignored.insert(part);
    group_person.push_back(joint < 0 ? -1 : person);
    group_joint.push_back(joint);
  }
  out.ignored_bodyparts.assign(ignored.begin(), ignored.end());
  if (std::none_of(group_joint.begin(), group_joint.end(), [](int j) { return j >= 0; })) {
    std::ostringstream exp;
    for (size_t j = 0; j < coco.size(); ++j) exp << (j ? ", " : "") << coco[j];
    TRIPOSE_FAIL(name << ": no DeepLabCut body part is a COCO-17 keypoint (expected names like " << exp.str()
                      << ", case and separators ignored; 'left_shoulder' works)");
  }
  const int np = static_cast<int>(person_index.size());
  // Data rows.
  std::vector<std::string> index_names;
  std::vector<DetectionFrame> frames;
  bool integer_index = true;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line == "\r") continue;
    TRIPOSE_CHECK(static_cast<int64_t>(frames.size()) < kMaxRows, name << ": more than " << kMaxRows << " rows");
    const std::vector<std::string> cells = SplitCsvLine(line);
    TRIPOSE_CHECK(cells.size() == width,
                  name << ": line " << line_no << " has " << cells.size() << " cells, the header " << width);
    std::string index;
    for (size_t i = 0; i < index_width; ++i) index += (i ? "/" : "") + cells[i];
    double idx = 0;
    integer_index = integer_index && index_width == 1 && ParseNumber(cells[0], &idx) && idx >= 0 && idx < 1e15 &&
                    idx == std::floor(idx);
    index_names.push_back(index);
    DetectionFrame f;
    std::vector<PersonDetection> people(static_cast<size_t>(np));
    for (PersonDetection& p : people) p.kp.assign(3 * coco.size(), 0.f);
    std::vector<char> any(static_cast<size_t>(np), 0);
    for (size_t g = 0; g < group_joint.size(); ++g) {
      if (group_joint[g] < 0 || group_person[g] < 0) continue;
      const size_t c = index_width + g * group;
      double v[3] = {0, 0, 1};
      bool present = true;
      for (size_t k = 0; k < group; ++k) {
        const std::string& cell = cells[c + k];
        if (cell.empty() || cell == "nan" || cell == "NaN") {
          present = false;
          continue;
        }
        TRIPOSE_CHECK(ParseNumber(cell, &v[k]) && std::isfinite(v[k]) && std::abs(v[k]) < kMaxAbs,
                      name << ": line " << line_no << ", column " << c + k + 1 << ": '" << cell.substr(0, 40)
                           << "' is not a finite number");
      }
      if (!present) continue;
      TRIPOSE_CHECK(v[2] >= -1e-3 && v[2] <= 1 + 1e-3,
                    name << ": line " << line_no << ", column " << c + 3 << ": likelihood " << v[2] << " outside [0, 1]");
      float* kp = people[static_cast<size_t>(group_person[g])].kp.data() + 3 * group_joint[g];
      kp[0] = static_cast<float>(v[0]);
      kp[1] = static_cast<float>(v[1]);
      kp[2] = static_cast<float>(std::clamp(v[2], 0.0, 1.0));
      any[static_cast<size_t>(group_person[g])] = 1;
    }
    for (int p = 0; p < np; ++p)
      if (any[static_cast<size_t>(p)]) {
        people[static_cast<size_t>(p)].source_id = np > 1 ? p : -1;
        f.people.push_back(std::move(people[static_cast<size_t>(p)]));
      }
    frames.push_back(std::move(f));
  }
  TRIPOSE_CHECK(!frames.empty(), name << ": a DeepLabCut CSV without data rows");
  std::vector<int64_t> numbers;
  if (integer_index) {
    for (const std::string& s : index_names) numbers.push_back(std::strtoll(s.c_str(), nullptr, 10));
  } else {
    numbers = FrameNumbersFromNames(index_names, name);
  }
  std::vector<size_t> order(frames.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return numbers[a] < numbers[b]; });
  for (size_t i = 1; i < order.size(); ++i)
    TRIPOSE_CHECK(numbers[order[i]] != numbers[order[i - 1]],
                  name << ": frame " << numbers[order[i]] << " appears twice ('" << index_names[order[i]] << "')");
  out.results.format = KeypointFormat::kCoco17;
  for (size_t i : order) {
    frames[i].frame_number = numbers[i];
    out.results.frames.push_back(std::move(frames[i]));
  }
  return out;
}

KeypointTrack ReadDeepLabCut(const std::string& path, const KeypointResultsOptions& options) {
  options.Check();
  TRIPOSE_CHECK(options.format == "auto" || options.format == "coco17",
                path << ": DeepLabCut CSVs are read as COCO-17 (--format auto or coco17), got '" << options.format
                     << "'");
  DeepLabCutCsv d = ParseDeepLabCutCsv(ReadFile(path), path);
  KeypointTrack track = SelectMainPerson(d.results.frames, KeypointFormat::kCoco17, options.select, path);
  track.detections = std::move(d.results.frames);
  return track;
}

}  // namespace tripose
