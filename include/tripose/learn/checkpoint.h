// The checkpoint files of a training run (MODEL_DIR/last.pt, last.prev.pt,
// best.pt): the framed container around a LibTorch archive, reading and
// validating one, and choosing the one to resume from. Written by the
// trainer (learn/trainer.h); read by resume, LoadLifter and `tripose infer`.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tripose/core/json.h"

namespace tripose {

struct CheckpointInfo {
  std::string path;
  int64_t epoch = 0;          // epochs completed (the next one to run is epoch+1)
  int64_t step_in_epoch = 0;  // steps of the next epoch already done
  int64_t global_step = 0;
  double best_val_mpjpe_mm = 0;
  int64_t best_epoch = 0;
  double epoch_loss_sum = 0;  // loss sum and count of the steps of the epoch in progress
  int64_t epoch_loss_n = 0;
  Json options;  // the TrainOptions JSON stored inside
};

// The checkpoint file around a LibTorch archive: an 8-byte magic
// "TPCKPT02", the archive's size and its FNV-1a 64 hash (little-endian
// uint64s), then the archive. UnframeCheckpoint checks all three and returns
// the archive; Error "<path>: not a complete tripose checkpoint ..." when the
// file is truncated or corrupt. LibTorch never sees a file that fails it.
std::string FrameCheckpoint(const std::string& libtorch_archive);
std::string UnframeCheckpoint(const std::string& file_bytes, const std::string& path);

// Reads and validates a whole checkpoint (every tensor), without building a
// model. Throws Error("<path>: not a complete tripose checkpoint ...") on a
// truncated or corrupt file.
CheckpointInfo ReadCheckpointInfo(const std::string& path);

// The last complete checkpoint in a model directory: of last.pt,
// last.prev.pt and best.pt, the loadable one with the highest global step.
// Unloadable candidates are reported in `skipped` (path: reason). Throws
// Error when none loads.
CheckpointInfo FindResumeCheckpoint(const std::string& model_dir, std::vector<std::string>* skipped = nullptr);

}  // namespace tripose
