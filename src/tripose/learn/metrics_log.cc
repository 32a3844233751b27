#include "tripose/learn/metrics_log.h"

#include <cmath>
#include <sstream>

#include "tripose/core/fs.h"

namespace tripose {

void MetricsLog::Add(const Json& line) { lines_.push_back(line.dump()); }

void MetricsLog::Flush() const {
  std::string all;
  for (const auto& l : lines_) all += l + "\n";
  WriteFileAtomic(path_, all);
}

void MetricsLog::LoadUpTo(int64_t global_step) {
  lines_.clear();
  if (!PathExists(path_)) return;
  std::istringstream is(ReadFile(path_));
  std::string line;
  while (std::getline(is, line)) {
    if (line.empty()) continue;
    const Json j = Json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) continue;  // a torn or foreign line
    if (j.is_object() && j.contains("step") && j["step"].is_number() && j["step"].get<int64_t>() <= global_step)
      lines_.push_back(line);
  }
}

Json SummaryToJson(const PoseErrorSummary& s, const std::string& reference) {
  Json j;
  j["reference"] = reference;
  auto num = [](double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); };
  j["mpjpe_mm"] = num(s.mpjpe_mm);
  j["n_mpjpe_mm"] = num(s.n_mpjpe_mm);
  j["p_mpjpe_mm"] = num(s.p_mpjpe_mm);
  j["frames"] = s.frames;
  j["frames_skipped"] = s.frames_skipped;
  return j;
}

}  // namespace tripose
