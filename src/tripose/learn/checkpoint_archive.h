// Internal: the LibTorch side of checkpoints, shared by the trainer and
// LoadLifter (learn/checkpoint.cc). The archive holds a "meta" JSON record
// (format, version, position, best score, the TrainOptions JSON), the
// module and optimiser records, and the torch CPU generator state.
#pragma once

#include <functional>
#include <limits>
#include <memory>
#include <string>

#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/learn/camnet.h"
#include "tripose/learn/checkpoint.h"
#include "tripose/learn/critic.h"
#include "tripose/learn/models.h"
#include "tripose/learn/train_options.h"

namespace tripose {

// The mutable state of a training run that checkpoints carry.
struct RunState {
  int64_t epoch = 0;          // epochs completed
  int64_t step_in_epoch = 0;  // steps of epoch `epoch` done
  int64_t global_step = 0;
  double best_val = std::numeric_limits<double>::quiet_NaN();
  int64_t best_epoch = 0;
  double epoch_loss_sum = 0;  // over the steps of epoch `epoch` done so far
  int64_t epoch_loss_n = 0;
};

// The networks and optimisers a checkpoint holds (camnet / critic when the mode uses them).
struct CheckpointNets {
  std::shared_ptr<LifterImpl> lifter;
  std::unique_ptr<torch::optim::Adam> opt;
  CamNet camnet{nullptr};
  std::unique_ptr<torch::optim::Adam> camnet_opt;
  Critic critic{nullptr};
  std::unique_ptr<torch::optim::SGD> critic_opt;
};

// The framed checkpoint file's bytes.
// `extra` (an object) is merged into the meta record (PackLifter's note).
std::string SerializeCheckpoint(const CheckpointNets& nets, const RunState& st, const TrainOptions& o,
                                const Json& extra = Json::object());

// Runs f; every exception but tripose's own Error becomes one Error
// "<path>: <what> (LibTorch: ...)". LibTorch's readers throw c10::Error,
// torch::jit::ErrorReport, std::out_of_range and others.
void AsCheckpointError(const std::string& path, const std::string& what, const std::function<void()>& f);

// Loads the archive of a checkpoint and its meta record into *info; every
// failure becomes one clear Error.
void LoadArchive(const std::string& path, torch::serialize::InputArchive* ar, CheckpointInfo* info,
                 const torch::Device& device = torch::kCPU);

// Loads record `key` into a module or optimiser.
template <typename M>
void LoadSub(torch::serialize::InputArchive& ar, const char* key, M& module, const std::string& path) {
  torch::serialize::InputArchive a;
  bool found = false;
  AsCheckpointError(path, std::string("not a complete tripose checkpoint (record '") + key + "' is corrupt)",
                    [&] { found = ar.try_read(key, a); });
  TRIPOSE_CHECK(found, path << ": checkpoint has no '" << key << "' record");
  AsCheckpointError(path, std::string("checkpoint record '") + key + "' does not match this model",
                    [&] { module.load(a); });
}

// Sets the torch CPU generator to the state stored in the archive.
void RestoreCpuGeneratorState(torch::serialize::InputArchive& ar, const std::string& path);

// MODEL_DIR/last.pt (the previous one kept as last.prev.pt) and, when best, best.pt.
void WriteCheckpointFiles(const std::string& out_dir, const std::string& bytes, bool best);

}  // namespace tripose
