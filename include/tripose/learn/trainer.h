// The trainer of the lifters: every training mode of `tripose train`, the
// validation metrics, the metrics log and checkpoints that resume exactly.
//
// Modes (the loss each step minimises; pred = lifter(window of camera i)):
//   supervised  w_T * MPJPE(pred, ground truth)                    (baseline)
//   mv-triang   w_T * L_T(pred, triangulation)
//   mv-reproj   w_R * L_R(pred, 2D of every view, R_{i->v})
//   mv          w_T * L_T + w_R * L_R                               (the paper's default)
//   mv+camnet   mv, with R_{i->v} replaced by dR_{iv} R_{i->v}, dR from the
//               camera-correction net (learn/camnet.h) on the windows of i and v
//   up3d        w_R * L_R(pred, camera i's own 2D only) + w_adv * WGAN generator
//               loss of a GRU motion critic (learn/critic.h) trained against
//               unpaired 3D motion (UnpairedPoses): n_critic SGD critic steps
//               per lifter step, critic weights clipped to [-clip, clip].
// Losses are learn/losses.h's. Optimiser: Adam (lr, betas 0.9/0.999) for the
// lifter (and the camera net), the lr multiplied by lr_decay after each epoch.
//
// Determinism (CPU): the initial weights come from torch::manual_seed(seed);
// the data order of epoch e depends only on (seed, e) (learn/dataset.h
// DataOrder); the unpaired poses of step s only on (seed, s); dropout uses
// the torch CPU generator, whose state is saved in every checkpoint. With
// the same thread count two runs give identical losses and weights, and a
// resumed run continues with exactly the losses of a run never interrupted.
//
// Output directory (options.out_dir):
//   options.json   the resolved options ({"train": ..., "data": ...}), written first
//   last.pt        the latest checkpoint (every epoch end, every checkpoint_every
//                  steps, and on a stop request); the previous one is kept as
//                  last.prev.pt
//   best.pt        the checkpoint with the lowest validation MPJPE so far
//   metrics.jsonl  one JSON object per line: {"kind":"step",...} every log_every
//                  steps and {"kind":"epoch",...} with the validation metrics
// Data parallel (TrainInputs::comm, learn/distributed.h): every rank runs
// Train() with the same options and data. Each global batch of `batch`
// samples (the same global order as one process) is split into contiguous
// shards, rank r taking samples [r*n/N, (r+1)*n/N); the loss counts are
// all-reduced before dividing and the gradients summed in buckets, so the
// step is that of one process on the whole batch up to float summation
// order. Rank 0 writes options.json, the checkpoints, metrics.jsonl and the
// progress bar; the others stay silent. Validation is sharded the same way
// and the predictions gathered, so every rank scores the whole set. A stop
// request on any rank stops every rank after the same step. Caveats: the
// TCN's batch-norm statistics are per shard (its running statistics are
// rank 0's, broadcast before every step as torch DDP does), so a TCN run is
// close to, not equal to, one process; dropout masks differ likewise; up3d
// (its critic steps) is single-process only.
//
// A checkpoint is a LibTorch archive (torch::save format) holding the model,
// optimiser state(s), critic / camera net when used, the position (epoch, step
// in epoch, global step), the best validation score and the torch generator
// state. It is written to memory, then with WriteFileAtomic (temp + rename).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "tripose/core/json.h"
#include "tripose/core/progress.h"
#include "tripose/geometry/metrics.h"
#include "tripose/learn/dataset.h"
#include "tripose/learn/models.h"
#include "tripose/learn/checkpoint.h"
#include "tripose/learn/train_options.h"

namespace tripose {

class Communicator;  // learn/distributed.h

struct EpochRecord {
  int64_t epoch = 0;        // 1-based number of the epoch completed
  int64_t global_step = 0;  // steps done when it ended
  double train_loss = 0;    // mean loss over its steps (a resumed epoch counts its earlier steps too)
  double lr = 0;
  PoseErrorSummary val;   // NaN / frames 0 without validation data
  PoseErrorSummary eval;  // against the ground truth (TrainInputs::eval); NaN / frames 0 without
  bool best = false;      // the best validation MPJPE so far
  double seconds = 0;
};

struct TrainResult {
  int64_t epochs_completed = 0;
  int64_t global_step = 0;
  bool interrupted = false;  // stopped by the on_step callback (TrainHooks)
  bool resumed = false;
  std::string resumed_from;         // checkpoint path
  std::vector<double> step_losses;  // the loss of every step run by this call, in order
  std::vector<EpochRecord> epochs;  // epochs completed by this call
  double best_val_mpjpe_mm = 0;     // NaN when never validated
  int64_t best_epoch = 0;
  std::string val_reference;    // "ground_truth", "triangulation" or "" (no validation)
  std::string last_checkpoint;  // path of the checkpoint written last (by rank 0)
  int world_size = 1;           // processes that trained together
  // What the run could not vouch for, e.g. an up3d critic that did not learn
  // (also written to metrics.jsonl as {"kind": "warning"} lines).
  std::vector<std::string> warnings;
  std::string BriefReport() const;
};

// up3d: below this mean Wasserstein estimate (minus the critic loss) over
// an epoch the critic has not learnt to tell real motion from lifted motion,
// and the lifter's depth follows a random function (the old default
// --critic-lr 1e-3 gave about 2e-4; the default 3 gives 0.02-0.35).
constexpr double kCriticMinWasserstein = 5e-3;

struct TrainInputs {
  const WindowDataset* train = nullptr;     // required
  const WindowDataset* val = nullptr;       // optional: validation every epoch (selects best.pt)
  const UnpairedPoses* unpaired = nullptr;  // up3d: the unpaired motion
  Json data;                                // data description written to options.json ("data")
  Communicator* comm = nullptr;             // data-parallel group; null or size 1: this process alone
  // Optional: scored every epoch and logged ("eval"), never used for
  // selection: the ground truth in the weakly supervised modes, which must
  // not choose their checkpoints by 3D labels.
  const WindowDataset* eval = nullptr;
};

// What a step callback tells the trainer (as Ceres' IterationCallback).
enum class TrainCallbackReturn { kContinue, kStop };

struct TrainHooks {
  // After every optimiser step: the global step (1-based) and its loss.
  // kStop: the trainer writes a checkpoint and returns, interrupted = true,
  // before the next step (data parallel: when any rank says so).
  std::function<TrainCallbackReturn(int64_t global_step, double loss)> on_step;
};

TrainResult Train(const TrainOptions& options, const TrainInputs& inputs, const TrainHooks& hooks = {});

// The training-time augmentation of a batch (AugmentOptions), drawn from
// `seed`: per sample, with probability flip_prob a mirror image (x -> -x in
// camera i and every view, left and right joints exchanged, R_{i->v} ->
// M R_{i->v} M with M = diag(-1, 1, 1): the mirrored world seen by mirrored
// cameras), then a roll by an angle in [-rotate_deg, rotate_deg] about camera
// i's optical axis (its 2D window, its own centre-frame view and its 3D
// targets rotate; R_{i->v} -> R_{i->v} Rz^T for the other views) and a 2D
// scale in [1-scale, 1+scale]. Consistent: a pose that re-projects exactly
// into every view before does so after (test learn/trainer). Sample n draws
// what sample first_sample + n of a batch augmented whole would (a data-
// parallel shard gets one process's augmentation).
void AugmentBatch(WindowBatch* batch, const AugmentOptions& options, uint64_t seed, int64_t first_sample = 0);

// The playback speeds of a batch of `batch` samples (AugmentOptions::speed),
// log-uniform in [1/speed, speed], drawn from `seed` as AugmentBatch draws
// (sample n gets what sample first_sample + n of the whole batch would);
// empty when speed is 1 (WindowDataset::Batch then plays every window as
// recorded).
std::vector<double> PlaybackSpeeds(const AugmentOptions& options, uint64_t seed, int64_t batch,
                                   int64_t first_sample = 0);

// A trained lifter for inference: reads MODEL_DIR/options.json and the
// checkpoint (`which`: "best" -> best.pt, falling back to last.pt; "last";
// or a path), puts the model in eval mode.
struct LoadedLifter {
  std::shared_ptr<LifterImpl> model;
  TrainOptions options;
  CheckpointInfo checkpoint;
};
// `model_dir` may also be a checkpoint file itself (a packed model).
LoadedLifter LoadLifter(const std::string& model_dir, const std::string& which = "best");

// A model for inference only: the lifter's weights and its options (no
// optimiser state, camera net or critic) of MODEL_DIR's checkpoint `which`,
// in the checkpoint format (meta "packed": true, and `note` as "note"),
// written atomically to `out`. LoadLifter and `tripose infer --model FILE`
// read it; --resume refuses it. Returns the file's size in bytes.
int64_t PackLifter(const std::string& model_dir, const std::string& which, const std::string& out,
                   const std::string& note);

// The lifter `tripose infer` uses without --model: lifter/default.pt under
// $TRIPOSE_MODELS_DIR, then <exe>/../share/tripose/models, then the source
// tree's models/ (committed; trained by scripts/train_default_lifter.sh).
// Throws Error listing the places looked at.
std::string DefaultLifterModel();

// In memory: lifts one camera's (F,17,3) pixel keypoints (x, y, confidence;
// NaN or confidence 0 where missing) of a width x height image to (F,17,3)
// root-relative 3D poses in that camera's frame, metres. Windows of the
// model's length are centred on each frame (edge padded), `batch` frames at
// a time on `device`. A frame without any 2D joint is NaN. `on_frames`
// (optional) is called with the frames done so far after every batch.
// flip_test: each window is also lifted mirrored (x -> -x, left and right
// joints exchanged), the mirrored prediction mirrored back, and the two
// averaged (test-time flip augmentation, as VideoPose3D evaluates); twice
// the forward cost.
struct LiftOptions {
  int64_t batch = 256;         // frames per forward pass (>= 1)
  std::string device = "cpu";  // cpu | cuda | cuda:N
  bool flip_test = false;
  std::function<void(int64_t)> on_frames;
};
struct LiftResult {
  JointArray pose3d_cam;  // (F,17,3)
  int64_t frames_without_2d = 0;
  double seconds = 0;  // forward passes only
};
LiftResult LiftSequence(const LoadedLifter& lifter, const JointArray& kp2d_px, int width, int height,
                        const LiftOptions& options = LiftOptions());

}  // namespace tripose
