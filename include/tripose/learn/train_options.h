// The options of a training run (TrainOptions) and their one field table,
// behind options.json, the checkpoints' copy of them, the resume check and
// the command line (cli/train_command.cc).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "tripose/core/json.h"
#include "tripose/core/progress.h"
#include "tripose/learn/dataset.h"
#include "tripose/learn/models.h"

namespace tripose {

enum class TrainMode { kSupervised, kMvTriang, kMvReproj, kMv, kMvCamnet, kUp3d };
// "supervised", "mv-triang", "mv-reproj", "mv", "mv+camnet", "up3d".
std::string TrainModeName(TrainMode mode);
// Throws Error listing the valid names.
TrainMode ParseTrainMode(const std::string& name);
bool ModeUsesTriangulation(TrainMode mode);  // L_T: mv-triang, mv, mv+camnet
bool ModeUsesRotations(TrainMode mode);      // multi-view L_R: mv-reproj, mv, mv+camnet
bool ModeUsesGroundTruth(TrainMode mode);    // supervised only

struct LossWeights {
  double triang = 1.0;       // w_T, on L_T (metres) / supervised MPJPE
  double reproj = 1.0;       // w_R, on L_R (unitless: poses normalised to unit norm)
  double adversarial = 0.1;  // w_adv, on the WGAN generator loss (up3d)
};

// Which views L_R compares the prediction with (learn/losses.h):
//   kAll:    every present view, the predicting one included, summed (the
//            models of earlier versions; its weight grows with the cameras)
//   kOthers: the other present views, averaged (the paper's pairs i != j)
enum class ReprojViews { kAll, kOthers };
// L_R's joint weights: the detector's confidences, or 1 for every detected joint.
enum class ReprojJointWeights { kBinary, kConfidence };

// Training-time augmentation of each sample (camera i's window and its
// targets, consistently; learn/trainer.h), drawn from (seed, step).
struct AugmentOptions {
  double flip_prob = 0.5;   // mirror left/right (x -> -x, L/R joints swapped, R_{i->v} -> M R M)
  double rotate_deg = 30;   // in-plane rotation about the optical axis, uniform in [-a, a] degrees
  double scale = 0;         // 2D scaled by a factor uniform in [1-s, 1+s] (only matters with --input-norm width)
  double speed = 1;         // playback speed log-uniform in [1/speed, speed] (>= 1; 1: off; WindowDataset::Batch)
};

struct TrainOptions {
  TrainMode mode = TrainMode::kMv;  // options.json and --mode use TrainModeName
  LifterSpec model;                 // kind gru|tcn|single, window (frames), hidden width
  int64_t epochs = 10;              // epochs to reach (a resumed run continues up to this)
  int64_t batch = 256;              // samples per step
  double lr = 1e-3;                 // Adam learning rate
  double lr_decay = 1.0;            // lr multiplier applied after each epoch, (0, 1]
  uint64_t seed = 1;                // weights, data order, unpaired sampling
  int threads = 0;                  // CPU threads (SetComputeThreads); 0: leave LibTorch's default
  std::string device = "cpu";       // cpu | cuda
  LossWeights weights;
  ReprojViews reproj_views = ReprojViews::kOthers;
  ReprojJointWeights reproj_joint_weights = ReprojJointWeights::kConfidence;
  AugmentOptions augment;
  // up3d
  int64_t n_critic = 5;          // critic steps per lifter step
  // The WGAN schedule's critic warm-up (Arjovsky et al.): the first
  // critic_warmup_steps lifter steps, and every critic_refresh_every-th
  // (0: never), take critic_warmup_iters critic steps instead of n_critic.
  int64_t critic_warmup_steps = 0;
  int64_t critic_warmup_iters = 100;
  int64_t critic_refresh_every = 0;
  double critic_lr = 3.0;        // SGD learning rate of the critic (a clipped critic has ~1e-3 gradients)
  double critic_clip = 0.01;     // critic weights clipped to [-clip, clip]
  int64_t critic_hidden = 128;   // GRU width of the critic
  int64_t critic_window = 9;     // frames of motion the critic scores (odd)
  bool critic_bones = false;     // the critic also sees bone vectors and lengths (CriticOptions::bone_features)
  UnpairedPoseOptions unpaired;  // virtual-camera pitch range of the unpaired poses
  // mv+camnet
  int64_t camnet_hidden = 0;  // GRU/FC width of the camera net; 0: the lifter's hidden
  // Loop control
  int64_t max_steps_per_epoch = 0;  // 0: a full pass over the training samples
  int64_t checkpoint_every = 0;     // steps between mid-epoch checkpoints; 0: epoch ends only
  int64_t log_every = 50;           // steps between "step" lines in metrics.jsonl
  int64_t val_batch = 1024;         // samples per validation forward pass
  std::string out_dir;              // MODEL_DIR (required)
  bool resume = false;              // continue from the last complete checkpoint in out_dir
  ProgressOptions progress;         // progress bar on stderr (auto: redraw on a TTY, else every 10%)
  void Check() const;

  // options.json's "train" object, and back (defaults for absent keys; the
  // keys marked required must be there). Both go through TrainOptionFields().
  Json ToJson() const;
  static TrainOptions FromJson(const Json& j, const std::string& where);
};

// One option of TrainOptions. This table is the one list of them: ToJson,
// FromJson, the resume check and `tripose train`'s flags all walk it.
struct TrainOptionField {
  enum class Type { kInt, kInt64, kUInt64, kDouble, kBool, kString, kChoice };
  std::string key;   // options.json path, '.' between levels ("weights.triang")
  std::string flag;  // command-line flag ("--w-triang"); empty: options.json only
  std::string help;  // the flag's help text
  Type type = Type::kDouble;
  bool required = false;             // FromJson: the key must be present
  // The value a file without the key was trained with (options of earlier
  // versions, before the option existed); null: the default.
  Json legacy;
  bool resume_invariant = false;     // a resumed run must keep the value (otherwise it is a different run)
  std::vector<std::string> choices;  // kChoice: the valid names
  // Scalar types: the member (int*, int64_t*, uint64_t*, double*, bool* or std::string* by type).
  std::function<void*(TrainOptions&)> member;
  // kChoice: the member's name, and setting it from a name (Error naming `where` on a bad one).
  std::function<std::string(const TrainOptions&)> get_name;
  std::function<void(TrainOptions&, const std::string& name, const std::string& where)> set_name;
};
const std::vector<TrainOptionField>& TrainOptionFields();

// Empty when `now` may resume a run trained with the options JSON `was`;
// otherwise "was trained with KEY = X, now Y" for the first resume-invariant
// option that differs.
std::string ResumeMismatch(const Json& was, const TrainOptions& now);

}  // namespace tripose
