// Internal: the trainer's MODEL_DIR/metrics.jsonl, one JSON object a line.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tripose/core/json.h"
#include "tripose/geometry/metrics.h"

namespace tripose {

// The lines are kept in memory and the file rewritten atomically on Flush,
// so that a killed run never leaves half a line.
class MetricsLog {
 public:
  explicit MetricsLog(std::string path = "") : path_(std::move(path)) {}
  void SetPath(std::string path) { path_ = std::move(path); }
  void Add(const Json& line);
  void Flush() const;
  // Reads the file back, keeping the lines of steps <= global_step (after a
  // resume); unparsable lines are dropped.
  void LoadUpTo(int64_t global_step);
  const std::vector<std::string>& lines() const { return lines_; }

 private:
  std::string path_;
  std::vector<std::string> lines_;
};

// {"reference", "mpjpe_mm", "n_mpjpe_mm", "p_mpjpe_mm" (null when not finite), "frames", "frames_skipped"}.
Json SummaryToJson(const PoseErrorSummary& s, const std::string& reference);

}  // namespace tripose
