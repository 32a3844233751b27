#include "tripose/learn/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <limits>
#include <sstream>

#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/skeleton.h"
#include "tripose/learn/camnet.h"
#include "tripose/learn/checkpoint_archive.h"
#include "tripose/learn/critic.h"
#include "tripose/learn/distributed.h"
#include "tripose/learn/losses.h"
#include "tripose/learn/metrics_log.h"
#include "tripose/learn/threading.h"

namespace tripose {

namespace {

constexpr int J = kNumJoints;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// The joint order with left and right exchanged (H36M-17).
torch::Tensor LeftRightPermutation() {
  std::vector<int64_t> perm(J);
  for (int j = 0; j < J; ++j) perm[j] = j;
  for (auto [a, b] : H36mLeftRightPairs()) {
    perm[a] = b;
    perm[b] = a;
  }
  return torch::tensor(perm, torch::kInt64);
}

// Mirrors x (channel 0 of the last axis) and exchanges left and right
// joints (axis `joint_axis`) where flip (B) is true, for tensors whose first
// axis is the sample.
torch::Tensor FlipPoints(const torch::Tensor& t, const torch::Tensor& flip, int64_t joint_axis, bool has_xyz) {
  if (!t.defined()) return t;
  torch::Tensor m = t.index_select(joint_axis, LeftRightPermutation().to(t.device()));
  if (has_xyz) {
    std::vector<int64_t> sign_shape(static_cast<size_t>(t.dim()), 1);
    sign_shape.back() = t.size(-1);
    torch::Tensor sign = torch::ones({t.size(-1)}, t.options());
    sign[0] = -1;
    m = m * sign.view(sign_shape);
  }
  std::vector<int64_t> shape(static_cast<size_t>(t.dim()), 1);
  shape[0] = t.size(0);
  return torch::where(flip.view(shape), m, t);
}

}  // namespace

std::vector<double> PlaybackSpeeds(const AugmentOptions& a, uint64_t seed, int64_t batch, int64_t first_sample) {
  TRIPOSE_CHECK(a.speed >= 1 && a.speed <= 10, "train: augment speed must be in [1, 10], got " << a.speed);
  if (a.speed == 1 || batch <= 0) return {};
  SplitMix64 rng(seed);
  for (int64_t k = 0; k < first_sample; ++k) rng.Next();
  std::vector<double> speeds(static_cast<size_t>(batch));
  const double log_max = std::log(a.speed);
  for (double& s : speeds) s = std::exp((2 * rng.Uniform01() - 1) * log_max);
  return speeds;
}

void AugmentBatch(WindowBatch* b, const AugmentOptions& a, uint64_t seed, int64_t first_sample) {
  const int64_t B = b->size();
  if (B == 0 || (a.flip_prob <= 0 && a.rotate_deg <= 0 && a.scale <= 0)) return;
  SplitMix64 rng(seed);
  for (int64_t k = 0; k < 3 * first_sample; ++k) rng.Next();
  std::vector<uint8_t> flip(static_cast<size_t>(B));
  std::vector<float> rot(static_cast<size_t>(B * 9)), rot2(static_cast<size_t>(B * 4)), scale(static_cast<size_t>(B));
  for (int64_t n = 0; n < B; ++n) {
    // Three draws per sample whatever the options, so that one option does
    // not shift the others' draws.
    const double uf = rng.Uniform01(), ur = rng.Uniform01(), us = rng.Uniform01();
    flip[n] = uf < a.flip_prob;
    const double th = (2 * ur - 1) * a.rotate_deg * M_PI / 180.0, c = std::cos(th), s = std::sin(th);
    const float R[9] = {float(c), float(-s), 0, float(s), float(c), 0, 0, 0, 1};
    std::copy(R, R + 9, rot.begin() + n * 9);
    rot2[n * 4 + 0] = float(c);
    rot2[n * 4 + 1] = float(-s);
    rot2[n * 4 + 2] = float(s);
    rot2[n * 4 + 3] = float(c);
    scale[n] = static_cast<float>(1 + (2 * us - 1) * a.scale);
  }
  const int64_t V = b->views2d.size(1);
  torch::Tensor self = torch::one_hot(b->view_index, V).to(torch::kFloat32);  // (B,V)
  // Mirror: every view's 2D, camera i's targets; R_{i->v} -> M R M, M = diag(-1, 1, 1).
  if (a.flip_prob > 0) {
    torch::Tensor f = torch::from_blob(flip.data(), {B}, torch::kUInt8).to(torch::kBool).clone();
    b->kp2d = FlipPoints(b->kp2d, f, 2, true);
    b->kp2d_mask = FlipPoints(b->kp2d_mask, f, 2, false);
    b->kp2d_conf = FlipPoints(b->kp2d_conf, f, 2, false);
    b->target3d = FlipPoints(b->target3d, f, 1, true);
    b->target_mask = FlipPoints(b->target_mask, f, 1, false);
    b->gt3d = FlipPoints(b->gt3d, f, 1, true);
    b->gt_mask = FlipPoints(b->gt_mask, f, 1, false);
    b->views2d = FlipPoints(b->views2d, f, 2, true);
    b->views_mask = FlipPoints(b->views_mask, f, 2, false);
    b->views_conf = FlipPoints(b->views_conf, f, 2, false);
    b->view_windows = FlipPoints(b->view_windows, f, 3, true);
    b->view_windows_mask = FlipPoints(b->view_windows_mask, f, 3, false);
    torch::Tensor M = torch::tensor({-1.f, 1.f, 1.f});
    torch::Tensor mrm = b->rot_i_to_v * M.view({1, 1, 3, 1}) * M.view({1, 1, 1, 3});
    b->rot_i_to_v = torch::where(f.view({B, 1, 1, 1}), mrm, b->rot_i_to_v);
  }
  // Roll about camera i's optical axis: its 2D (window and centre view) and
  // targets rotate by Rz; the other views' rotations become R_{i->v} Rz^T.
  if (a.rotate_deg > 0 || a.scale > 0) {
    torch::Tensor Rz = torch::from_blob(rot.data(), {B, 3, 3}, torch::kFloat32).clone();
    torch::Tensor R2 = torch::from_blob(rot2.data(), {B, 2, 2}, torch::kFloat32).clone();
    torch::Tensor S = torch::from_blob(scale.data(), {B}, torch::kFloat32).clone();
    torch::Tensor A = R2 * S.view({B, 1, 1});  // 2D map of camera i: scale * rotation
    auto map2d = [&](const torch::Tensor& x) {  // (B, ..., 2): rows times A^T
      std::vector<int64_t> shape(static_cast<size_t>(x.dim()), 1);
      shape[0] = B;
      const torch::Tensor a00 = A.select(1, 0).select(1, 0), a01 = A.select(1, 0).select(1, 1);
      const torch::Tensor a10 = A.select(1, 1).select(1, 0), a11 = A.select(1, 1).select(1, 1);
      shape.pop_back();
      const torch::Tensor u = x.select(-1, 0), v = x.select(-1, 1);
      return torch::stack({a00.view(shape) * u + a01.view(shape) * v, a10.view(shape) * u + a11.view(shape) * v}, -1);
    };
    b->kp2d = map2d(b->kp2d);
    torch::Tensor own = map2d(b->views2d);
    b->views2d = torch::where(self.view({B, V, 1, 1}) > 0, own, b->views2d);
    auto rotate3 = [&](const torch::Tensor& p) {  // (B, J, 3) -> rows times Rz^T
      return p.defined() ? torch::matmul(p, Rz.transpose(1, 2)) : p;
    };
    b->target3d = rotate3(b->target3d);
    b->gt3d = rotate3(b->gt3d);
    torch::Tensor rr = torch::matmul(b->rot_i_to_v, Rz.transpose(1, 2).unsqueeze(1));
    b->rot_i_to_v = torch::where(self.view({B, V, 1, 1}) > 0, b->rot_i_to_v, rr);
  }
}

// ---------------------------------------------------------------------------

std::string TrainResult::BriefReport() const {
  std::ostringstream ss;
  ss << (interrupted ? "interrupted" : "finished") << " after " << epochs_completed << " epoch(s), " << global_step
     << " step(s)";
  if (resumed) ss << " (resumed from " << resumed_from << ")";
  if (!epochs.empty()) ss << "; last train loss " << epochs.back().train_loss;
  if (!val_reference.empty() && std::isfinite(best_val_mpjpe_mm))
    ss << "; best validation MPJPE " << std::fixed << std::setprecision(1) << best_val_mpjpe_mm << " mm (epoch "
       << best_epoch << ", vs " << val_reference << ")";
  if (!last_checkpoint.empty()) ss << "; checkpoint " << last_checkpoint;
  return ss.str();
}

// ---------------------------------------------------------------------------

int64_t PackLifter(const std::string& model_dir, const std::string& which, const std::string& out,
                   const std::string& note) {
  const LoadedLifter l = LoadLifter(model_dir, which);
  CheckpointNets nets;
  nets.lifter = l.model;
  RunState st;
  st.epoch = l.checkpoint.epoch;
  st.global_step = l.checkpoint.global_step;
  st.best_val = l.checkpoint.best_val_mpjpe_mm;
  st.best_epoch = l.checkpoint.best_epoch;
  TrainOptions o = l.options;
  o.out_dir = "";  // the training machine's folder means nothing where the model ships
  o.resume = false;
  Json extra = Json::object();
  if (!note.empty()) extra["note"] = note;
  extra["packed_from"] = l.checkpoint.path;
  std::string bytes = SerializeCheckpoint(nets, st, o, extra);
  WriteFileAtomic(out, bytes);
  return static_cast<int64_t>(bytes.size());
}

std::string DefaultLifterModel() {
  const std::string rel = "lifter/default.pt";
  std::vector<std::string> tried;
  if (const char* env = std::getenv("TRIPOSE_MODELS_DIR"); env && *env) tried.push_back(JoinPath(env, rel));
  tried.push_back(JoinPath(ExecutableDir(), "../share/tripose/models/" + rel));
#ifdef TRIPOSE_SOURCE_MODELS_DIR
  tried.push_back(JoinPath(TRIPOSE_SOURCE_MODELS_DIR, rel));
#endif
  for (const std::string& p : tried)
    if (PathExists(p)) return p;
  std::string list;
  for (const std::string& p : tried) list += "\n  " + p;
  TRIPOSE_FAIL("no default lifter found; looked for:" << list
                                                      << "\nGive --model MODEL_DIR (a `tripose train` output) or a "
                                                         "packed model file");
}

LoadedLifter LoadLifter(const std::string& model_dir, const std::string& which) {
  std::string path;
  if (std::filesystem::is_regular_file(model_dir)) {
    path = model_dir;  // a packed model (or any checkpoint file)
  } else if (which == "best") {
    path = JoinPath(model_dir, "best.pt");
    if (!PathExists(path)) path = JoinPath(model_dir, "last.pt");
  } else if (which == "last") {
    path = JoinPath(model_dir, "last.pt");
  } else {
    path = which;
  }
  TRIPOSE_CHECK(PathExists(path), model_dir << ": no checkpoint (" << path << " is missing; was `tripose train --out "
                                            << model_dir << "` run?)");
  torch::serialize::InputArchive ar;
  LoadedLifter out;
  LoadArchive(path, &ar, &out.checkpoint);
  out.options = TrainOptions::FromJson(out.checkpoint.options, path + " options");
  out.model = MakeLifter(out.options.model);
  LoadSub(ar, "model", *out.model, path);
  out.model->eval();
  return out;
}

// ---------------------------------------------------------------------------

namespace {

class Trainer {
 public:
  Trainer(const TrainOptions& o, const TrainInputs& in, const TrainHooks& hooks)
      : o_(o), in_(in), hooks_(hooks), mode_(o.mode), device_(torch::kCPU) {}

  TrainResult Run();

 private:
  void CheckInputs() const;
  void BuildNets();
  void Resume(TrainResult* r);
  double Step(const std::vector<int64_t>& indices, Json* terms);
  struct StepTerm {
    const char* name;
    double weight;  // in the loss; 0: a logged statistic only
    LossParts parts;
  };
  std::vector<StepTerm> Losses(const std::vector<int64_t>& indices);
  std::vector<StepTerm> ZeroTerms() const;
  PoseErrorSummary Validate(const WindowDataset& v);
  void Agreed(const std::string& what, const std::function<void()>& fn);
  std::vector<torch::Tensor> TrainedParameters() const;
  void SyncFromRankZero(bool parameters);
  bool StopNow() const { return world_ > 1 ? stop_agreed_ : stop_requested_; }
  bool main_rank() const { return rank_ == 0; }
  void SaveCheckpoint(bool best, TrainResult* r);
  int64_t StepsPerEpoch() const;
  void SetLearningRate(double lr);

  TrainOptions o_;
  const TrainInputs& in_;
  const TrainHooks& hooks_;
  TrainMode mode_;
  torch::Device device_;
  CheckpointNets nets_;
  RunState st_;
  MetricsLog log_;
  Communicator* comm_ = nullptr;
  int rank_ = 0, world_ = 1;
  std::unique_ptr<GradientBuckets> buckets_;
  int64_t shard_offset_ = 0;     // this rank's first sample in the global batch of the current step
  bool stop_requested_ = false;  // this rank's on_step callback said kStop
  bool stop_agreed_ = false;     // data parallel: some rank asked to stop (reduced with the last step)
};

void Trainer::CheckInputs() const {
  TRIPOSE_CHECK(in_.train != nullptr, "train: no training data");
  if (world_ > 1) {
    TRIPOSE_CHECK(mode_ != TrainMode::kUp3d,
                  "train --mode up3d: data-parallel training is not supported (the "
                  "critic steps run on one process); use one process");
    TRIPOSE_CHECK(o_.model.kind != LifterKind::kTcn || o_.batch / world_ >= 2,
                  "train --model tcn: batch norm needs >= 2 samples per process: batch " << o_.batch << " over "
                                                                                         << world_ << " processes");
  }
  const WindowDataset& d = *in_.train;
  const std::string m = "train --mode " + TrainModeName(o_.mode);
  const int64_t want = o_.model.kind == LifterKind::kSingle ? 1 : o_.model.window;
  TRIPOSE_CHECK(d.window() == want,
                m << ": the training windows have " << d.window() << " frames, the model needs " << want);
  for (const WindowDataset* w : {in_.train, in_.val, in_.eval})
    if (w)
      TRIPOSE_CHECK(w->options().causal == o_.model.causal,
                    m << ": the model is " << (o_.model.causal ? "causal" : "centred") << " but a dataset's windows are "
                      << (w->options().causal ? "causal" : "centred") << " (WindowDatasetOptions::causal)");
  if (in_.val)
    TRIPOSE_CHECK(in_.val->window() == want,
                  m << ": the validation windows have " << in_.val->window() << " frames, the model needs " << want);
  if (in_.eval)
    TRIPOSE_CHECK(in_.eval->window() == want,
                  m << ": the evaluation windows have " << in_.eval->window() << " frames, the model needs " << want);
  if (ModeUsesTriangulation(mode_))
    TRIPOSE_CHECK(d.has_triangulation(), m << ": needs triangulated targets (--triangulation TRIANG_DIR)");
  if (ModeUsesRotations(mode_))
    TRIPOSE_CHECK(d.has_rotations(), m << ": needs the calibrated rig's rotations (--cameras CAMERAS.json)");
  if (ModeUsesGroundTruth(mode_))
    TRIPOSE_CHECK(d.has_ground_truth(), m << ": needs the capture's ground truth");
  else
    TRIPOSE_CHECK(!d.has_ground_truth(), m << ": the training data must not load ground truth (only supervised does)");
  if (mode_ == TrainMode::kMvCamnet)
    TRIPOSE_CHECK(d.options().load_view_windows, m << ": the training data must load the windows of every view");
  if (mode_ == TrainMode::kUp3d)
    TRIPOSE_CHECK(in_.unpaired != nullptr && in_.unpaired->frames() > 0,
                  m << ": needs unpaired 3D poses (other sequences' ground truth or a motion file)");
}

void Trainer::BuildNets() {
  // Everything random at initialisation is drawn here, right after the seed.
  torch::manual_seed(o_.seed);
  nets_.lifter = MakeLifter(o_.model);
  nets_.lifter->to(device_);
  nets_.opt = std::make_unique<torch::optim::Adam>(nets_.lifter->parameters(), torch::optim::AdamOptions(o_.lr));
  if (mode_ == TrainMode::kMvCamnet) {
    const int64_t h = o_.camnet_hidden > 0 ? o_.camnet_hidden : o_.model.hidden;
    CamNetOptions co;
    co.hidden(h).fc_width(h == 1024 ? 1000 : h).num_blocks(o_.model.num_blocks);
    nets_.camnet = CamNet(co);
    nets_.camnet->to(device_);
    nets_.camnet_opt =
        std::make_unique<torch::optim::Adam>(nets_.camnet->parameters(), torch::optim::AdamOptions(o_.lr));
  }
  if (mode_ == TrainMode::kUp3d) {
    CriticOptions co;
    co.hidden(o_.critic_hidden);
    co.bone_features(o_.critic_bones);
    nets_.critic = Critic(co);
    nets_.critic->to(device_);
    nets_.critic->ClipWeights(o_.critic_clip);
    nets_.critic_opt =
        std::make_unique<torch::optim::SGD>(nets_.critic->parameters(), torch::optim::SGDOptions(o_.critic_lr));
  }
}

void Trainer::SetLearningRate(double lr) {
  for (auto& g : nets_.opt->param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
  if (nets_.camnet_opt)
    for (auto& g : nets_.camnet_opt->param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
}

int64_t Trainer::StepsPerEpoch() const {
  const int64_t n = in_.train->size();
  int64_t steps = (n + o_.batch - 1) / o_.batch;
  // A last batch of one sample is dropped (batch norm needs two).
  if (steps > 1 && n % o_.batch == 1) --steps;
  // Data parallel: the same for a last batch whose smallest shard is one sample.
  if (world_ > 1 && o_.model.kind == LifterKind::kTcn && steps > 1 && n % o_.batch != 0 && (n % o_.batch) / world_ < 2)
    --steps;
  if (o_.max_steps_per_epoch > 0) steps = std::min(steps, o_.max_steps_per_epoch);
  return std::max<int64_t>(steps, 1);
}

void Trainer::Resume(TrainResult* r) {
  std::vector<std::string> skipped;
  const CheckpointInfo info = FindResumeCheckpoint(o_.out_dir, &skipped);
  for (const auto& s : skipped) std::cerr << "train: skipping unusable checkpoint: " << s << "\n";
  const std::string mismatch = ResumeMismatch(info.options, o_);
  TRIPOSE_CHECK(mismatch.empty(), info.path << ": " << mismatch << "; resume with the same value or train afresh");
  torch::serialize::InputArchive ar;
  CheckpointInfo again;
  LoadArchive(info.path, &ar, &again, device_);
  LoadSub(ar, "model", *nets_.lifter, info.path);
  LoadSub(ar, "optimizer", *nets_.opt, info.path);
  if (nets_.camnet) {
    LoadSub(ar, "camnet", *nets_.camnet, info.path);
    LoadSub(ar, "camnet_optimizer", *nets_.camnet_opt, info.path);
  }
  if (nets_.critic) {
    LoadSub(ar, "critic", *nets_.critic, info.path);
    LoadSub(ar, "critic_optimizer", *nets_.critic_opt, info.path);
  }
  RestoreCpuGeneratorState(ar, info.path);
  st_.epoch = info.epoch;
  st_.step_in_epoch = info.step_in_epoch;
  st_.global_step = info.global_step;
  st_.best_val = info.best_val_mpjpe_mm;
  st_.best_epoch = info.best_epoch;
  st_.epoch_loss_sum = info.epoch_loss_sum;
  st_.epoch_loss_n = info.epoch_loss_n;
  log_.LoadUpTo(st_.global_step);
  r->resumed = true;
  r->resumed_from = info.path;
}

std::vector<Trainer::StepTerm> Trainer::ZeroTerms() const {
  // The terms of each mode, zero: what a rank with an empty shard contributes.
  auto zero = [] { return torch::zeros({}, torch::kFloat32); };
  auto term = [&](const char* name, double w, double min_count) {
    return StepTerm{name, w, {zero(), zero(), min_count}};
  };
  switch (mode_) {
    case TrainMode::kSupervised:
      return {term("mpjpe", o_.weights.triang, 1e-12)};
    case TrainMode::kMvTriang:
      return {term("l_t", o_.weights.triang, 1e-12)};
    case TrainMode::kMvReproj:
      return {term("l_r", o_.weights.reproj, 1.0)};
    case TrainMode::kMv:
      return {term("l_t", o_.weights.triang, 1e-12), term("l_r", o_.weights.reproj, 1.0)};
    case TrainMode::kMvCamnet:
      return {term("l_t", o_.weights.triang, 1e-12), term("l_r", o_.weights.reproj, 1.0), term("camnet_deg", 0, 1.0)};
    case TrainMode::kUp3d:
      break;
  }
  TRIPOSE_FAIL("train --mode " << TrainModeName(o_.mode) << ": no data-parallel terms");
}

std::vector<Trainer::StepTerm> Trainer::Losses(const std::vector<int64_t>& indices) {
  const WindowDataset& d = *in_.train;
  // The augmentation of this step depends only on (seed, step) and the
  // sample's place in the global batch: data parallel, each rank draws what
  // one process would for its slice.
  const uint64_t aug_seed =
      o_.seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(st_.global_step) * 0xBF58476D1CE4E5B9ull + 29;
  WindowBatch b =
      d.Batch(indices, PlaybackSpeeds(o_.augment, aug_seed ^ 0x94D049BB133111EBull,
                                      static_cast<int64_t>(indices.size()), shard_offset_));
  AugmentBatch(&b, o_.augment, aug_seed, shard_offset_);
  auto dev = [&](const torch::Tensor& t) { return t.defined() ? t.to(device_) : t; };
  nets_.lifter->train();
  torch::Tensor pred = nets_.lifter->forward(LifterInput(dev(b.kp2d), dev(b.kp2d_conf), o_.model));
  // L_R: the views compared (the others, averaged, or all, summed) and the joint weights.
  const ViewReduction reduction =
      o_.reproj_views == ReprojViews::kOthers ? ViewReduction::kMean : ViewReduction::kSum;
  torch::Tensor present = dev(b.view_present);
  if (o_.reproj_views == ReprojViews::kOthers)
    present = present * (1 - torch::one_hot(dev(b.view_index), d.num_views()).to(present.dtype()));
  const torch::Tensor joint_w =
      o_.reproj_joint_weights == ReprojJointWeights::kConfidence ? dev(b.views_conf) : dev(b.views_mask);
  std::vector<StepTerm> t;
  // A plain value as parts (x / 1 is exact): the up3d terms.
  auto whole = [&](const torch::Tensor& v) { return LossParts{v, torch::ones({}, v.options()), 1.0}; };
  switch (mode_) {
    case TrainMode::kSupervised:
      t.push_back({"mpjpe", o_.weights.triang, TriangulationLossParts(pred, dev(b.gt3d), dev(b.gt_mask))});
      break;
    case TrainMode::kMvTriang:
      t.push_back({"l_t", o_.weights.triang, TriangulationLossParts(pred, dev(b.target3d), dev(b.target_mask))});
      break;
    case TrainMode::kMvReproj:
      t.push_back({"l_r", o_.weights.reproj,
                   ReprojectionLossParts(pred, dev(b.views2d), dev(b.rot_i_to_v), present, joint_w, reduction)});
      break;
    case TrainMode::kMv:
      t.push_back({"l_t", o_.weights.triang, TriangulationLossParts(pred, dev(b.target3d), dev(b.target_mask))});
      t.push_back({"l_r", o_.weights.reproj,
                   ReprojectionLossParts(pred, dev(b.views2d), dev(b.rot_i_to_v), present, joint_w, reduction)});
      break;
    case TrainMode::kMvCamnet: {
      t.push_back({"l_t", o_.weights.triang, TriangulationLossParts(pred, dev(b.target3d), dev(b.target_mask))});
      // dR for every (i, v): the camera net on cat(window_i, window_v).
      const int64_t B = b.size(), V = d.num_views(), T = d.window();
      torch::Tensor wi = dev(b.kp2d).unsqueeze(1).expand({B, V, T, J, 2});
      torch::Tensor x = torch::cat({wi, dev(b.view_windows)}, 4).reshape({B * V, T, J, 4});
      nets_.camnet->train();
      torch::Tensor dR = nets_.camnet->forward(x).view({B, V, 3, 3});
      torch::Tensor self = torch::one_hot(dev(b.view_index), V).to(dR.dtype()).view({B, V, 1, 1});
      torch::Tensor eye = torch::eye(3, dR.options()).view({1, 1, 3, 3});
      dR = self * eye + (1 - self) * dR;
      torch::Tensor rot = torch::matmul(dR, dev(b.rot_i_to_v));
      t.push_back({"l_r", o_.weights.reproj, ReprojectionLossParts(pred, dev(b.views2d), rot, present, joint_w, reduction)});
      // Mean correction angle (degrees) over the other present views, for the log.
      torch::NoGradGuard ng;
      torch::Tensor tr = dR.diagonal(0, 2, 3).sum(-1);
      torch::Tensor ang = torch::acos(((tr - 1) / 2).clamp(-1, 1)) * (180.0 / M_PI);
      torch::Tensor w = (1 - self.view({B, V})) * dev(b.view_present);
      t.push_back({"camnet_deg", 0, {(ang * w).sum(), w.sum(), 1.0}});
      break;
    }
    case TrainMode::kUp3d: {
      const int64_t B = b.size(), h = d.window() / 2;
      torch::Tensor idx = dev(b.view_index).view({B, 1});
      torch::Tensor own2d = dev(b.kp2d).select(1, h).unsqueeze(1);          // (B,1,17,2)
      torch::Tensor own_mask = (o_.reproj_joint_weights == ReprojJointWeights::kConfidence ? dev(b.kp2d_conf)
                                                                                             : dev(b.kp2d_mask))
                                   .select(1, h)
                                   .unsqueeze(1);  // (B,1,17)
      torch::Tensor own_present = dev(b.view_present).gather(1, idx);       // (B,1)
      torch::Tensor eye = torch::eye(3, pred.options()).expand({B, 1, 3, 3});
      t.push_back({"l_r", o_.weights.reproj, ReprojectionLossParts(pred, own2d, eye, own_present, own_mask)});
      // Fake motion: the lifter on consecutive frames around the first
      // ceil(B / L) samples of the batch.
      const int64_t L = o_.critic_window;
      const int64_t n = std::max<int64_t>(1, (B + L - 1) / L);
      std::vector<int64_t> sub(indices.begin(), indices.begin() + std::min<int64_t>(n, B));
      torch::Tensor win_conf;
      torch::Tensor win = dev(d.ConsecutiveWindows(sub, L, &win_conf));
      const int64_t m = static_cast<int64_t>(sub.size());
      torch::Tensor fake =
          nets_.lifter
              ->forward(LifterInput(win.view({m * L, d.window(), J, 2}), dev(win_conf).view({m * L, d.window(), J}),
                                    o_.model))
              .view({m, L, J, 3});
      fake = fake - fake.narrow(2, 0, 1);
      // The unpaired poses of this step depend only on (seed, step).
      SplitMix64 rng(o_.seed * 0xD1B54A32D192ED03ull + static_cast<uint64_t>(st_.global_step) + 17);
      torch::Tensor critic_loss;
      nets_.critic->train();
      const int64_t step = st_.global_step;
      const bool warm = step < o_.critic_warmup_steps ||
                        (o_.critic_refresh_every > 0 && step > 0 && step % o_.critic_refresh_every == 0);
      const int64_t critic_steps = warm ? o_.critic_warmup_iters : o_.n_critic;
      for (int64_t k = 0; k < critic_steps; ++k) {
        torch::Tensor real = dev(in_.unpaired->Sample(m, L, &rng, o_.unpaired));
        torch::Tensor lc = WganCriticLoss(nets_.critic->forward(real), nets_.critic->forward(fake.detach()));
        nets_.critic_opt->zero_grad();
        lc.backward();
        nets_.critic_opt->step();
        nets_.critic->ClipWeights(o_.critic_clip);
        critic_loss = lc.detach();
      }
      t.push_back({"critic", 0, whole(critic_loss)});
      t.push_back({"adv", o_.weights.adversarial, whole(WganGeneratorLoss(nets_.critic->forward(fake)))});
      break;
    }
  }
  return t;
}

double Trainer::Step(const std::vector<int64_t>& batch, Json* terms) {
  // This rank's shard of the global batch: a contiguous slice, so that the
  // ranks together see exactly the batch of one process.
  const int64_t n = static_cast<int64_t>(batch.size());
  const std::vector<int64_t> indices(batch.begin() + n * rank_ / world_, batch.begin() + n * (rank_ + 1) / world_);
  shard_offset_ = n * rank_ / world_;
  if (world_ > 1) SyncFromRankZero(/*parameters=*/false);  // batch-norm statistics, as torch DDP
  std::vector<StepTerm> t = indices.empty() ? ZeroTerms() : Losses(indices);
  const size_t K = t.size();
  // Data parallel: the global count and sum of every term (the stop flag rides along).
  std::vector<double> global_count(K), global_sum(K);
  if (world_ > 1) {
    torch::Tensor stats = torch::zeros({static_cast<int64_t>(2 * K + 1)}, torch::kFloat64);
    for (size_t k = 0; k < K; ++k) {
      stats[k] = t[k].parts.count.item<double>();
      stats[K + k] = t[k].parts.sum.item<double>();
    }
    stats[2 * K] = stop_requested_ ? 1.0 : 0.0;
    if (comm_->backend() == "nccl") stats = stats.to(device_);
    std::vector<torch::Tensor> v{stats};
    comm_->AllreduceSum(v);
    stats = v[0].to(torch::kCPU);
    for (size_t k = 0; k < K; ++k) {
      global_count[k] = stats[k].item<double>();
      global_sum[k] = stats[K + k].item<double>();
    }
    stop_agreed_ = stats[2 * K].item<double>() > 0;
  }
  torch::Tensor loss;
  double value = 0;
  for (size_t k = 0; k < K; ++k) {
    const LossParts& p = t[k].parts;
    // One process: sum / count. Data parallel: this shard's sum over the
    // global count, whose gradients summed over the ranks are the gradient
    // of the global sum / global count.
    torch::Tensor v = world_ > 1 ? p.sum / std::max(global_count[k], p.min_count) : p.Value();
    const double shown = world_ > 1 ? global_sum[k] / std::max(global_count[k], p.min_count) : v.item<double>();
    (*terms)[t[k].name] = shown;
    if (!loss.defined()) loss = torch::zeros({}, v.options());
    if (t[k].weight != 0) {
      loss = loss + t[k].weight * v;
      value += t[k].weight * shown;
    }
  }
  nets_.opt->zero_grad();
  if (nets_.camnet_opt) nets_.camnet_opt->zero_grad();
  if (!indices.empty()) loss.backward();
  if (world_ > 1) buckets_->AllreduceSum(*comm_);
  nets_.opt->step();
  if (nets_.camnet_opt) nets_.camnet_opt->step();
  const double v = world_ > 1 ? value : loss.item<double>();
  TRIPOSE_CHECK(std::isfinite(v), "train: the loss became " << v << " at step " << st_.global_step + 1
                                                            << " (lower --lr, or check the input data)");
  return v;
}

PoseErrorSummary Trainer::Validate(const WindowDataset& v) {
  const int64_t N = v.size();
  // Data parallel: each rank predicts its slice, the slices are gathered.
  const int64_t lo = N * rank_ / world_, hi = N * (rank_ + 1) / world_;
  JointArray pred(N), ref(N);
  torch::NoGradGuard no_grad;
  nets_.lifter->eval();
  std::vector<torch::Tensor> chunks;
  for (int64_t s = lo; s < hi; s += o_.val_batch) {
    const int64_t e = std::min(hi, s + o_.val_batch);
    std::vector<int64_t> idx;
    for (int64_t k = s; k < e; ++k) idx.push_back(k);
    torch::Tensor conf;
    torch::Tensor xy = v.Windows(idx, &conf);
    chunks.push_back(
        nets_.lifter->forward(LifterInput(xy.to(device_), conf.to(device_), o_.model)).to(torch::kFloat32));
  }
  torch::Tensor local =
      chunks.empty() ? torch::zeros({0, J, 3}, torch::TensorOptions().device(device_)) : torch::cat(chunks, 0);
  if (world_ > 1) {
    if (comm_->backend() != "nccl") local = local.to(torch::kCPU);
    local = comm_->AllgatherRows(local.contiguous());
  }
  torch::Tensor all = local.to(torch::kCPU).contiguous();
  TRIPOSE_CHECK(all.size(0) == N, "train: validation gathered " << all.size(0) << " of " << N << " predictions");
  std::copy(all.data_ptr<float>(), all.data_ptr<float>() + N * J * 3, pred.data.begin());
  for (int64_t k = 0; k < N; ++k) v.ReferencePose(k, ref.data.data() + k * J * 3);
  nets_.lifter->train();
  return ScorePoses(pred, ref);
}

void Trainer::Agreed(const std::string& what, const std::function<void()>& fn) {
  if (world_ > 1)
    comm_->RunAgreed(what, fn);
  else
    fn();
}

std::vector<torch::Tensor> Trainer::TrainedParameters() const {
  std::vector<torch::Tensor> p = nets_.lifter->parameters();
  if (nets_.camnet)
    for (const auto& q : nets_.camnet->parameters()) p.push_back(q);
  return p;
}

void Trainer::SyncFromRankZero(bool parameters) {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> t = nets_.lifter->buffers();
  if (nets_.camnet)
    for (const auto& q : nets_.camnet->buffers()) t.push_back(q);
  if (parameters)
    for (const auto& q : TrainedParameters()) t.push_back(q);
  if (!t.empty()) comm_->Broadcast(t, 0);
}

void Trainer::SaveCheckpoint(bool best, TrainResult* r) {
  r->last_checkpoint = JoinPath(o_.out_dir, "last.pt");
  if (!main_rank()) return;  // rank 0 writes; the ranks hold the same weights
  log_.Flush();
  WriteCheckpointFiles(o_.out_dir, SerializeCheckpoint(nets_, st_, o_), best);
}

TrainResult Trainer::Run() {
  if (in_.comm) {
    comm_ = in_.comm;
    rank_ = comm_->rank();
    world_ = comm_->size();
  }
  TrainResult r;
  r.best_val_mpjpe_mm = kNaN;
  r.world_size = world_;
  if (in_.val) r.val_reference = in_.val->has_ground_truth() ? "ground_truth" : "triangulation";
  // Every rank checks and builds; a failure on one rank fails them all.
  Agreed("setting up training", [&] {
    o_.Check();
    CheckInputs();
    if (o_.device != "cpu") {
      TRIPOSE_CHECK(torch::cuda::is_available(), "train --device " << o_.device
                                                                   << ": no CUDA device (this LibTorch build has no "
                                                                      "CUDA or no GPU is visible)");
      device_ = torch::Device(o_.device);
    }
    if (o_.threads > 0) SetComputeThreads(o_.threads);
    if (!main_rank()) o_.progress.style = ProgressOptions::Style::kSilent;
    if (main_rank()) MakeDirs(o_.out_dir);
    log_.SetPath(JoinPath(o_.out_dir, "metrics.jsonl"));
    BuildNets();
    if (o_.resume) {
      Resume(&r);  // every rank reads the checkpoint (MODEL_DIR must be visible to all)
    } else if (main_rank()) {
      TRIPOSE_CHECK(!PathExists(JoinPath(o_.out_dir, "last.pt")),
                    o_.out_dir << ": already holds a training run (last.pt); pass --resume to continue it or choose "
                                  "another --out");
    }
  });
  if (world_ > 1) {
    SyncFromRankZero(/*parameters=*/true);
    buckets_ = std::make_unique<GradientBuckets>(TrainedParameters(),
                                                 static_cast<int64_t>(comm_->options().bucket_mb * 1024 * 1024));
  }
  if (main_rank()) {
    Json resolved;
    resolved["format"] = "tripose-model";
    resolved["version"] = 1;
    resolved["train"] = o_.ToJson();
    resolved["data"] = in_.data;
    resolved["train_samples"] = in_.train->size();
    resolved["val_samples"] = in_.val ? in_.val->size() : 0;
    resolved["val_reference"] = r.val_reference;
    resolved["eval_samples"] = in_.eval ? in_.eval->size() : 0;  // ground truth, reported, not used for selection
    resolved["parameters"] = CountParameters(*nets_.lifter);
    Json par = {{"world_size", world_}};
    if (world_ > 1) {
      par["backend"] = comm_->backend();
      par["bucket_mb"] = comm_->options().bucket_mb;
      par["buckets"] = buckets_->num_buckets();
      par["shard"] = "contiguous slice [r*n/N, (r+1)*n/N) of every global batch";
    }
    resolved["parallel"] = par;
    WriteJsonFile(JoinPath(o_.out_dir, "options.json"), resolved);
  }

  const DataOrder order(o_.seed, in_.train->size());
  const int64_t steps = StepsPerEpoch();
  for (; st_.epoch < o_.epochs; ++st_.epoch, st_.step_in_epoch = 0) {
    const auto t0 = std::chrono::steady_clock::now();
    const double lr = o_.lr * std::pow(o_.lr_decay, static_cast<double>(st_.epoch));
    SetLearningRate(lr);
    const std::vector<int64_t> perm = order.Epoch(st_.epoch);
    ProgressBar bar("epoch " + std::to_string(st_.epoch + 1) + "/" + std::to_string(o_.epochs), steps, o_.progress);
    if (st_.step_in_epoch == 0) {
      st_.epoch_loss_sum = 0;
      st_.epoch_loss_n = 0;
    }
    bar.Update(st_.step_in_epoch);
    double wasserstein_sum = 0;  // up3d: minus the critic loss, over this call's steps of the epoch
    int64_t wasserstein_n = 0;
    for (; st_.step_in_epoch < steps; ++st_.step_in_epoch) {
      if (StopNow()) {
        bar.Finish("stopped");
        SaveCheckpoint(false, &r);
        r.interrupted = true;
        r.epochs_completed = st_.epoch;
        r.global_step = st_.global_step;
        r.best_val_mpjpe_mm = st_.best_val;
        r.best_epoch = st_.best_epoch;
        return r;
      }
      const int64_t s = st_.step_in_epoch * o_.batch;
      const int64_t e = std::min<int64_t>(s + o_.batch, static_cast<int64_t>(perm.size()));
      const std::vector<int64_t> idx(perm.begin() + s, perm.begin() + e);
      Json terms = Json::object();
      const double loss = Step(idx, &terms);
      if (terms.contains("critic")) {
        wasserstein_sum -= terms["critic"].get<double>();
        ++wasserstein_n;
      }
      ++st_.global_step;
      r.step_losses.push_back(loss);
      st_.epoch_loss_sum += loss;
      ++st_.epoch_loss_n;
      if (st_.global_step % o_.log_every == 0)
        log_.Add({{"kind", "step"},
                  {"epoch", st_.epoch + 1},
                  {"step", st_.global_step},
                  {"loss", loss},
                  {"terms", terms},
                  {"lr", lr}});
      char suffix[64];
      std::snprintf(suffix, sizeof suffix, "loss %.5g", loss);
      bar.Update(st_.step_in_epoch + 1, suffix);
      if (hooks_.on_step && hooks_.on_step(st_.global_step, loss) == TrainCallbackReturn::kStop) stop_requested_ = true;
      if (o_.checkpoint_every > 0 && st_.global_step % o_.checkpoint_every == 0 && st_.step_in_epoch + 1 < steps) {
        ++st_.step_in_epoch;  // the position after this step
        SaveCheckpoint(false, &r);
        --st_.step_in_epoch;
      }
    }
    EpochRecord rec;
    rec.epoch = st_.epoch + 1;
    rec.global_step = st_.global_step;
    rec.train_loss = st_.epoch_loss_n ? st_.epoch_loss_sum / st_.epoch_loss_n : kNaN;
    rec.lr = lr;
    rec.val.mpjpe_mm = rec.val.n_mpjpe_mm = rec.val.p_mpjpe_mm = kNaN;
    rec.eval.mpjpe_mm = rec.eval.n_mpjpe_mm = rec.eval.p_mpjpe_mm = kNaN;
    if (in_.val) rec.val = Validate(*in_.val);
    if (in_.eval) rec.eval = Validate(*in_.eval);
    rec.best = in_.val && std::isfinite(rec.val.mpjpe_mm) && !(rec.val.mpjpe_mm >= st_.best_val);
    if (rec.best) {
      st_.best_val = rec.val.mpjpe_mm;
      st_.best_epoch = rec.epoch;
    }
    rec.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    char suffix[128];
    if (in_.val && in_.eval)
      std::snprintf(suffix, sizeof suffix, "loss %.5g  val MPJPE %.1f mm (%s), %.1f mm (ground truth, not used)",
                    rec.train_loss, rec.val.mpjpe_mm, r.val_reference.c_str(), rec.eval.mpjpe_mm);
    else if (in_.val)
      std::snprintf(suffix, sizeof suffix, "loss %.5g  val MPJPE %.1f mm (%s)", rec.train_loss, rec.val.mpjpe_mm,
                    r.val_reference.c_str());
    else if (in_.eval)
      std::snprintf(suffix, sizeof suffix, "loss %.5g  MPJPE %.1f mm (ground truth, not used)", rec.train_loss,
                    rec.eval.mpjpe_mm);
    else
      std::snprintf(suffix, sizeof suffix, "loss %.5g", rec.train_loss);
    bar.Finish(suffix);
    Json line = {{"kind", "epoch"},
                 {"epoch", rec.epoch},
                 {"step", rec.global_step},
                 {"lr", lr},
                 {"train_loss", std::isfinite(rec.train_loss) ? Json(rec.train_loss) : Json(nullptr)},
                 {"best", rec.best},
                 {"seconds", rec.seconds}};
    if (in_.val) line["val"] = SummaryToJson(rec.val, r.val_reference);
    if (in_.eval) line["eval"] = SummaryToJson(rec.eval, "ground_truth");
    const bool critic_idle = wasserstein_n > 0 && !(wasserstein_sum / wasserstein_n >= kCriticMinWasserstein);
    if (wasserstein_n > 0) line["critic_wasserstein"] = wasserstein_sum / wasserstein_n;
    log_.Add(line);
    if (critic_idle && st_.epoch + 1 == o_.epochs) {
      std::ostringstream w;
      w << "up3d: the critic did not learn (mean Wasserstein estimate " << wasserstein_sum / wasserstein_n
        << " in the last epoch, below " << kCriticMinWasserstein
        << "): the lifter's depth follows an untrained critic and its poses can be far off while L_R looks "
           "normal; raise --critic-lr (default 3)";
      r.warnings.push_back(w.str());
      log_.Add({{"kind", "warning"}, {"step", st_.global_step}, {"message", w.str()}});
    }
    // Position: this epoch done.
    ++st_.epoch;
    st_.step_in_epoch = 0;
    SaveCheckpoint(rec.best, &r);
    --st_.epoch;
    r.epochs.push_back(rec);
  }
  r.epochs_completed = st_.epoch;
  r.global_step = st_.global_step;
  r.best_val_mpjpe_mm = st_.best_val;
  r.best_epoch = st_.best_epoch;
  return r;
}

}  // namespace

TrainResult Train(const TrainOptions& options, const TrainInputs& inputs, const TrainHooks& hooks) {
  Trainer t(options, inputs, hooks);
  return t.Run();
}

LiftResult LiftSequence(const LoadedLifter& lifter, const JointArray& kp, int width, int height,
                        const LiftOptions& options) {
  TRIPOSE_CHECK(lifter.model, "LiftSequence: no model loaded");
  TRIPOSE_CHECK(options.batch >= 1, "LiftSequence: batch must be >= 1, got " << options.batch);
  TRIPOSE_CHECK(kp.joints == kNumJoints && kp.channels == 3 && kp.frames >= 1,
                "LiftSequence: keypoints must be (F,17,3) with F >= 1, got (" << kp.frames << "," << kp.joints << ","
                                                                              << kp.channels << ")");
  const torch::Device device = options.device == "cpu" ? torch::Device(torch::kCPU) : torch::Device(options.device);
  constexpr int J = kNumJoints;
  const int64_t T = lifter.model->window();
  const int64_t F = kp.frames;
  std::vector<float> xy, mask, conf;
  NormalizeKeypoints(kp, width, height, &xy, &mask, &conf);
  LiftResult r;
  r.pose3d_cam = JointArray(F, J, 3, std::numeric_limits<float>::quiet_NaN());
  torch::NoGradGuard no_grad;
  const auto t0 = std::chrono::steady_clock::now();
  for (int64_t b = 0; b < F; b += options.batch) {
    const int64_t e = std::min(F, b + options.batch);
    const bool causal = lifter.options.model.causal;
    const torch::Tensor w = MakeWindows(xy, F, b, e, T, causal), c = MakeJointWindows(conf, F, b, e, T, causal);
    torch::Tensor p = lifter.model->forward(LifterInput(w, c, lifter.options.model).to(device));
    if (options.flip_test) {
      // The mirror image of every window, lifted and mirrored back.
      const torch::Tensor all = torch::ones({e - b}, torch::kBool);
      torch::Tensor pm = lifter.model->forward(
          LifterInput(FlipPoints(w, all, 2, true), FlipPoints(c, all, 2, false), lifter.options.model).to(device));
      pm = FlipPoints(pm.to(torch::kCPU), all, 1, true).to(p.device());
      p = 0.5 * (p + pm);
    }
    p = (p - p.narrow(1, 0, 1)).to(torch::kCPU, torch::kFloat32).contiguous();  // root-relative
    std::copy(p.data_ptr<float>(), p.data_ptr<float>() + (e - b) * J * 3, r.pose3d_cam.data.begin() + b * J * 3);
    if (options.on_frames) options.on_frames(e);
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (int64_t f = 0; f < F; ++f) {
    bool any = false;
    for (int j = 0; j < J; ++j) any = any || mask[f * J + j] > 0;
    if (!any) {
      ++r.frames_without_2d;
      std::fill(r.pose3d_cam.data.begin() + f * J * 3, r.pose3d_cam.data.begin() + (f + 1) * J * 3,
                std::numeric_limits<float>::quiet_NaN());
    }
  }
  return r;
}

}  // namespace tripose
