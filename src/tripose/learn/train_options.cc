#include "tripose/learn/train_options.h"

#include <cmath>
#include <sstream>
#include <type_traits>

#include "tripose/core/error.h"

namespace tripose {

std::string TrainModeName(TrainMode m) {
  switch (m) {
    case TrainMode::kSupervised:
      return "supervised";
    case TrainMode::kMvTriang:
      return "mv-triang";
    case TrainMode::kMvReproj:
      return "mv-reproj";
    case TrainMode::kMv:
      return "mv";
    case TrainMode::kMvCamnet:
      return "mv+camnet";
    case TrainMode::kUp3d:
      return "up3d";
  }
  return "?";
}

TrainMode ParseTrainMode(const std::string& name) {
  for (TrainMode m : {TrainMode::kSupervised, TrainMode::kMvTriang, TrainMode::kMvReproj, TrainMode::kMv,
                      TrainMode::kMvCamnet, TrainMode::kUp3d})
    if (TrainModeName(m) == name) return m;
  TRIPOSE_FAIL("train: unknown mode '" << name
                                       << "' (expected supervised, mv-triang, mv-reproj, mv, mv+camnet or up3d)");
}

bool ModeUsesTriangulation(TrainMode m) {
  return m == TrainMode::kMvTriang || m == TrainMode::kMv || m == TrainMode::kMvCamnet;
}
bool ModeUsesRotations(TrainMode m) {
  return m == TrainMode::kMvReproj || m == TrainMode::kMv || m == TrainMode::kMvCamnet;
}
bool ModeUsesGroundTruth(TrainMode m) { return m == TrainMode::kSupervised; }

void TrainOptions::Check() const {
  TRIPOSE_CHECK(model.window >= 1 && model.window % 2 == 1, "train: window must be odd and >= 1, got " << model.window);
  TRIPOSE_CHECK(model.hidden >= 1, "train: hidden must be >= 1, got " << model.hidden);
  TRIPOSE_CHECK(epochs >= 1, "train: epochs must be >= 1, got " << epochs);
  TRIPOSE_CHECK(batch >= 1, "train: batch must be >= 1, got " << batch);
  TRIPOSE_CHECK(lr > 0 && std::isfinite(lr), "train: lr must be positive, got " << lr);
  TRIPOSE_CHECK(lr_decay > 0 && lr_decay <= 1, "train: lr_decay must be in (0, 1], got " << lr_decay);
  TRIPOSE_CHECK(threads >= 0, "train: threads must be >= 0, got " << threads);
  TRIPOSE_CHECK(device == "cpu" || device == "cuda" || device.rfind("cuda:", 0) == 0,
                "train: device must be cpu or cuda[:N], got '" << device << "'");
  TRIPOSE_CHECK(weights.triang >= 0 && weights.reproj >= 0 && weights.adversarial >= 0,
                "train: loss weights must be >= 0");
  TRIPOSE_CHECK(n_critic >= 1, "train: n_critic must be >= 1, got " << n_critic);
  TRIPOSE_CHECK(critic_warmup_steps >= 0, "train: critic_warmup_steps must be >= 0, got " << critic_warmup_steps);
  TRIPOSE_CHECK(critic_warmup_iters >= 1, "train: critic_warmup_iters must be >= 1, got " << critic_warmup_iters);
  TRIPOSE_CHECK(critic_refresh_every >= 0, "train: critic_refresh_every must be >= 0, got " << critic_refresh_every);
  TRIPOSE_CHECK(critic_lr > 0, "train: critic_lr must be positive, got " << critic_lr);
  TRIPOSE_CHECK(critic_clip > 0, "train: critic_clip must be positive, got " << critic_clip);
  TRIPOSE_CHECK(critic_hidden >= 1, "train: critic_hidden must be >= 1, got " << critic_hidden);
  TRIPOSE_CHECK(critic_window >= 1 && critic_window % 2 == 1,
                "train: critic_window must be odd, got " << critic_window);
  unpaired.Check();
  TRIPOSE_CHECK(camnet_hidden >= 0, "train: camnet_hidden must be >= 0, got " << camnet_hidden);
  TRIPOSE_CHECK(max_steps_per_epoch >= 0, "train: max_steps_per_epoch must be >= 0");
  TRIPOSE_CHECK(checkpoint_every >= 0, "train: checkpoint_every must be >= 0");
  TRIPOSE_CHECK(log_every >= 1, "train: log_every must be >= 1, got " << log_every);
  TRIPOSE_CHECK(val_batch >= 1, "train: val_batch must be >= 1, got " << val_batch);
  TRIPOSE_CHECK(!out_dir.empty(), "train: the output directory (--out) is required");
  TRIPOSE_CHECK(model.fc_width >= 0, "train: fc_width must be >= 0 (0: by --hidden), got " << model.fc_width);
  TRIPOSE_CHECK(augment.flip_prob >= 0 && augment.flip_prob <= 1,
                "train: flip_prob must be in [0, 1], got " << augment.flip_prob);
  TRIPOSE_CHECK(augment.rotate_deg >= 0 && augment.rotate_deg <= 180,
                "train: rotate_deg must be in [0, 180], got " << augment.rotate_deg);
  TRIPOSE_CHECK(augment.scale >= 0 && augment.scale < 1, "train: augment scale must be in [0, 1), got " << augment.scale);
  TRIPOSE_CHECK(augment.speed >= 1 && augment.speed <= 10,
                "train: augment speed must be in [1, 10] (1: off), got " << augment.speed);
  progress.Check();
}

namespace {

using Type = TrainOptionField::Type;

template <class T>
constexpr Type TypeOf() {
  if constexpr (std::is_same_v<T, int>) return Type::kInt;
  if constexpr (std::is_same_v<T, int64_t>) return Type::kInt64;
  if constexpr (std::is_same_v<T, uint64_t>) return Type::kUInt64;
  if constexpr (std::is_same_v<T, double>) return Type::kDouble;
  if constexpr (std::is_same_v<T, bool>) return Type::kBool;
  if constexpr (std::is_same_v<T, std::string>) return Type::kString;
}

constexpr bool kInvariant = true;
constexpr bool kRequired = true;

// A scalar option; `get` returns a reference to the member.
template <class Get>
TrainOptionField Scalar(const char* key, const char* flag, const char* help, Get get, bool resume_invariant = false,
                        bool required = false) {
  using T = std::remove_reference_t<decltype(get(std::declval<TrainOptions&>()))>;
  TrainOptionField f;
  f.key = key;
  f.flag = flag;
  f.help = help;
  f.type = TypeOf<T>();
  f.required = required;
  f.resume_invariant = resume_invariant;
  f.member = [get](TrainOptions& o) -> void* { return &get(o); };
  return f;
}

TrainOptionField Choice(const char* key, const char* flag, const char* help, std::vector<std::string> choices,
                        std::function<std::string(const TrainOptions&)> get_name,
                        std::function<void(TrainOptions&, const std::string&, const std::string&)> set_name,
                        bool resume_invariant, bool required) {
  TrainOptionField f;
  f.key = key;
  f.flag = flag;
  f.help = help;
  f.type = Type::kChoice;
  f.required = required;
  f.resume_invariant = resume_invariant;
  f.choices = std::move(choices);
  f.get_name = std::move(get_name);
  f.set_name = std::move(set_name);
  return f;
}

TrainOptionField WithLegacy(TrainOptionField f, Json legacy) {
  f.legacy = std::move(legacy);
  return f;
}

std::vector<std::string> SplitKey(const std::string& key) {
  std::vector<std::string> parts;
  std::string cur;
  std::istringstream is(key);
  while (std::getline(is, cur, '.')) parts.push_back(cur);
  return parts;
}

// The value at a dotted path, or null when any level is missing.
const Json* Find(const Json& j, const std::string& key) {
  const Json* cur = &j;
  for (const std::string& k : SplitKey(key)) {
    if (!cur->is_object()) return nullptr;
    auto it = cur->find(k);
    if (it == cur->end()) return nullptr;
    cur = &*it;
  }
  return cur;
}

Json ValueOf(const TrainOptionField& f, const TrainOptions& o) {
  if (f.type == Type::kChoice) return f.get_name(o);
  void* p = f.member(const_cast<TrainOptions&>(o));
  switch (f.type) {
    case Type::kInt:
      return *static_cast<int*>(p);
    case Type::kInt64:
      return *static_cast<int64_t*>(p);
    case Type::kUInt64:
      return *static_cast<uint64_t*>(p);
    case Type::kDouble:
      return *static_cast<double*>(p);
    case Type::kBool:
      return *static_cast<bool*>(p);
    case Type::kString:
      return *static_cast<std::string*>(p);
    case Type::kChoice:
      break;
  }
  return nullptr;
}

// Throws Json::exception on a value of the wrong type (FromJson turns it into an Error).
void SetFrom(const TrainOptionField& f, const Json& v, TrainOptions* o, const std::string& where) {
  if (f.type == Type::kChoice) {
    f.set_name(*o, v.get<std::string>(), where + " " + f.key);
    return;
  }
  void* p = f.member(*o);
  switch (f.type) {
    case Type::kInt:
      *static_cast<int*>(p) = v.get<int>();
      break;
    case Type::kInt64:
      *static_cast<int64_t*>(p) = v.get<int64_t>();
      break;
    case Type::kUInt64:
      *static_cast<uint64_t*>(p) = v.get<uint64_t>();
      break;
    case Type::kDouble:
      *static_cast<double*>(p) = v.get<double>();
      break;
    case Type::kBool:
      *static_cast<bool*>(p) = v.get<bool>();
      break;
    case Type::kString:
      *static_cast<std::string*>(p) = v.get<std::string>();
      break;
    case Type::kChoice:
      break;
  }
}

std::vector<TrainOptionField> MakeFields() {
  using O = TrainOptions;
  std::vector<TrainOptionField> f;
  f.push_back(Choice(
      "mode", "--mode", "supervised | mv-triang | mv-reproj | mv | mv+camnet | up3d",
      {"supervised", "mv-triang", "mv-reproj", "mv", "mv+camnet", "up3d"},
      [](const O& o) { return TrainModeName(o.mode); },
      [](O& o, const std::string& n, const std::string&) { o.mode = ParseTrainMode(n); }, kInvariant, kRequired));
  f.push_back(Choice(
      "model.kind", "--model", "lifter: gru (GRUA) | tcn (VideoPose3D) | single (GRUA, one frame)",
      {"gru", "tcn", "single"}, [](const O& o) { return LifterKindName(o.model.kind); },
      [](O& o, const std::string& n, const std::string& where) { o.model.kind = ParseLifterKind(n, where); },
      kInvariant, kRequired));
  f.push_back(Scalar(
      "model.window", "--window", "frames per window (odd; tcn: a power of 3; single: 1)",
      [](O& o) -> int64_t& { return o.model.window; }, kInvariant, kRequired));
  f.push_back(Scalar(
      "model.hidden", "--hidden",
      "GRU width and FC width together (1024 -> FC 1000, the full size; 256: a small CPU model; tcn: "
      "channels)",
      [](O& o) -> int64_t& { return o.model.hidden; }, kInvariant, kRequired));
  f.push_back(Scalar(
      "model.num_blocks", "--blocks", "residual blocks of the FC head",
      [](O& o) -> int64_t& { return o.model.num_blocks; }, kInvariant));
  f.push_back(Scalar(
      "model.dropout", "--dropout", "dropout probability (tcn)", [](O& o) -> double& { return o.model.dropout; },
      kInvariant));
  f.push_back(WithLegacy(
      Scalar("model.fc_width", "--fc-width",
             "width of the GRU lifter's FC head (the paper: 1000 whatever the GRU); 0: as --hidden (1000 at 1024)",
             [](O& o) -> int64_t& { return o.model.fc_width; }, kInvariant),
      0));
  f.push_back(WithLegacy(
      Choice(
          "model.input", "--input-norm",
          "2D input: root (every frame centred on the pelvis, the window scaled to unit RMS size: position and "
          "size in the image do not matter) | frame (as root, each frame scaled by itself: needed by the "
          "streaming lifter) | width (divided by the image width only)",
          {"root", "frame", "width"}, [](const O& o) { return LifterInputNormName(o.model.input); },
          [](O& o, const std::string& n, const std::string& where) { o.model.input = ParseLifterInputNorm(n, where); },
          kInvariant, false),
      "width"));
  f.push_back(WithLegacy(
      Scalar("model.confidence", "--input-confidence",
             "feed the detector's confidence as a third channel per joint (0 where missing)",
             [](O& o) -> bool& { return o.model.confidence; }, kInvariant),
      false));
  f.push_back(WithLegacy(
      Scalar("model.causal", "--causal",
             "windows of past frames only (f-T+1..f): no look-ahead; what `tripose infer --stream` and live "
             "video need (with --input-norm frame or width)",
             [](O& o) -> bool& { return o.model.causal; }, kInvariant),
      false));
  f.push_back(Scalar("epochs", "--epochs", "epochs (a resumed run continues up to this many)",
                     [](O& o) -> int64_t& { return o.epochs; }));
  f.push_back(Scalar(
      "batch", "--batch", "samples per step", [](O& o) -> int64_t& { return o.batch; }, kInvariant));
  f.push_back(Scalar(
      "lr", "--lr", "Adam learning rate", [](O& o) -> double& { return o.lr; }, kInvariant));
  f.push_back(Scalar(
      "lr_decay", "--lr-decay", "learning-rate factor applied after every epoch",
      [](O& o) -> double& { return o.lr_decay; }, kInvariant));
  f.push_back(Scalar(
      "seed", "--seed", "seed of the weights, the data order and the unpaired sampling",
      [](O& o) -> uint64_t& { return o.seed; }, kInvariant));
  f.push_back(
      Scalar("threads", "--threads", "CPU threads (0: LibTorch's default)", [](O& o) -> int& { return o.threads; }));
  f.push_back(Scalar("device", "--device", "cpu | cuda (needs a CUDA LibTorch)",
                     [](O& o) -> std::string& { return o.device; }));
  f.push_back(Scalar(
      "weights.triang", "--w-triang", "weight of L_T (and of the supervised MPJPE)",
      [](O& o) -> double& { return o.weights.triang; }, kInvariant));
  f.push_back(Scalar(
      "weights.reproj", "--w-reproj", "weight of L_R", [](O& o) -> double& { return o.weights.reproj; }, kInvariant));
  f.push_back(Scalar(
      "weights.adversarial", "--w-adv", "weight of the WGAN generator loss (up3d)",
      [](O& o) -> double& { return o.weights.adversarial; }, kInvariant));
  f.push_back(WithLegacy(
      Choice(
          "reproj_views", "--reproj-views",
          "views L_R compares with: others (the other present views, averaged: the paper's pairs) | all (every "
          "present view, the predicting one included, summed)",
          {"others", "all"}, [](const O& o) { return o.reproj_views == ReprojViews::kAll ? "all" : "others"; },
          [](O& o, const std::string& n, const std::string& where) {
            TRIPOSE_CHECK(n == "all" || n == "others", where << ": expected others or all, got '" << n << "'");
            o.reproj_views = n == "all" ? ReprojViews::kAll : ReprojViews::kOthers;
          },
          kInvariant, false),
      "all"));
  f.push_back(WithLegacy(
      Choice(
          "reproj_joint_weights", "--reproj-joint-weights",
          "L_R's joint weights: confidence (the detector's, in [0, 1]) | binary (1 for every detected joint)",
          {"confidence", "binary"},
          [](const O& o) {
            return o.reproj_joint_weights == ReprojJointWeights::kBinary ? "binary" : "confidence";
          },
          [](O& o, const std::string& n, const std::string& where) {
            TRIPOSE_CHECK(n == "binary" || n == "confidence",
                          where << ": expected confidence or binary, got '" << n << "'");
            o.reproj_joint_weights = n == "binary" ? ReprojJointWeights::kBinary : ReprojJointWeights::kConfidence;
          },
          kInvariant, false),
      "binary"));
  f.push_back(WithLegacy(
      Scalar("augment.flip_prob", "--flip-prob",
             "augmentation: probability of mirroring a sample left/right (its targets and rig rotations with it)",
             [](O& o) -> double& { return o.augment.flip_prob; }, kInvariant),
      0.0));
  f.push_back(WithLegacy(
      Scalar("augment.rotate_deg", "--rotate-deg",
             "augmentation: in-plane rotation about the optical axis, uniform in [-deg, deg] (camera roll)",
             [](O& o) -> double& { return o.augment.rotate_deg; }, kInvariant),
      0.0));
  f.push_back(WithLegacy(
      Scalar("augment.scale", "--scale-aug",
             "augmentation: 2D scaled by a factor in [1-s, 1+s] (matters only with --input-norm width)",
             [](O& o) -> double& { return o.augment.scale; }, kInvariant),
      0.0));
  f.push_back(WithLegacy(
      Scalar("augment.speed", "--speed-aug",
             "augmentation: each window replayed at a speed log-uniform in [1/s, s], interpolated between frames "
             "(the centre frame and its targets unchanged; 1: off)",
             [](O& o) -> double& { return o.augment.speed; }, kInvariant),
      1.0));
  f.push_back(Scalar(
      "n_critic", "--n-critic", "critic steps per lifter step (up3d)", [](O& o) -> int64_t& { return o.n_critic; },
      kInvariant));
  f.push_back(WithLegacy(
      Scalar("critic_warmup_steps", "--critic-warmup-steps",
             "up3d: the first N lifter steps take --critic-warmup-iters critic steps each (the WGAN schedule's "
             "warm-up; 0: none)",
             [](O& o) -> int64_t& { return o.critic_warmup_steps; }, kInvariant),
      0));
  f.push_back(Scalar(
      "critic_warmup_iters", "--critic-warmup-iters",
      "up3d: critic steps per lifter step during the warm-up and the refreshes",
      [](O& o) -> int64_t& { return o.critic_warmup_iters; }, kInvariant));
  f.push_back(WithLegacy(
      Scalar("critic_refresh_every", "--critic-refresh-every",
             "up3d: every N-th lifter step also takes --critic-warmup-iters critic steps (0: never)",
             [](O& o) -> int64_t& { return o.critic_refresh_every; }, kInvariant),
      0));
  f.push_back(Scalar(
      "critic_lr", "--critic-lr", "SGD learning rate of the critic (up3d)", [](O& o) -> double& { return o.critic_lr; },
      kInvariant));
  f.push_back(Scalar(
      "critic_clip", "--critic-clip", "critic weight clipping bound (up3d)",
      [](O& o) -> double& { return o.critic_clip; }, kInvariant));
  f.push_back(Scalar(
      "critic_hidden", "--critic-hidden", "GRU width of the motion critic (up3d)",
      [](O& o) -> int64_t& { return o.critic_hidden; }, kInvariant));
  f.push_back(WithLegacy(
      Scalar("critic_bones", "--critic-bones",
             "up3d: the critic also sees each pose's bone vectors and bone lengths (a clipped critic cannot build "
             "lengths from coordinates)",
             [](O& o) -> bool& { return o.critic_bones; }, kInvariant),
      false));
  f.push_back(Scalar(
      "critic_window", "--critic-window", "frames of motion the critic scores (odd, up3d)",
      [](O& o) -> int64_t& { return o.critic_window; }, kInvariant));
  f.push_back(Scalar(
      "unpaired.pitch_min_deg", "--unpaired-pitch-min",
      "up3d: smallest downward tilt of the virtual camera of the unpaired poses, degrees",
      [](O& o) -> double& { return o.unpaired.pitch_min_deg; }, kInvariant));
  f.push_back(Scalar(
      "unpaired.pitch_max_deg", "--unpaired-pitch-max",
      "up3d: largest downward tilt of the virtual camera of the unpaired poses, degrees",
      [](O& o) -> double& { return o.unpaired.pitch_max_deg; }, kInvariant));
  f.push_back(Scalar(
      "camnet_hidden", "--camnet-hidden", "width of the camera-correction net (0: --hidden)",
      [](O& o) -> int64_t& { return o.camnet_hidden; }, kInvariant));
  f.push_back(Scalar(
      "max_steps_per_epoch", "--max-steps", "steps per epoch at most (0: a full pass)",
      [](O& o) -> int64_t& { return o.max_steps_per_epoch; }, kInvariant));
  f.push_back(Scalar("checkpoint_every", "--checkpoint-every", "steps between mid-epoch checkpoints (0: epoch ends)",
                     [](O& o) -> int64_t& { return o.checkpoint_every; }));
  f.push_back(Scalar("log_every", "--log-every", "steps between step lines in metrics.jsonl",
                     [](O& o) -> int64_t& { return o.log_every; }));
  f.push_back(Scalar("val_batch", "--val-batch", "samples per validation forward pass",
                     [](O& o) -> int64_t& { return o.val_batch; }));
  f.push_back(Scalar("out_dir", "--out", "MODEL_DIR (required)", [](O& o) -> std::string& { return o.out_dir; }));
  f.push_back(Scalar("resume", "--resume", "continue the run in MODEL_DIR from its last complete checkpoint",
                     [](O& o) -> bool& { return o.resume; }));
  f.push_back(Choice(
      "progress.style", "--progress",
      "progress on stderr: auto (redraw on a terminal, else a line every 10%) | terminal | lines | silent",
      {"auto", "terminal", "lines", "silent"}, [](const O& o) { return ProgressStyleName(o.progress.style); },
      [](O& o, const std::string& n, const std::string& where) { o.progress.style = ParseProgressStyle(n, where); },
      false, false));
  f.push_back(Scalar("progress.percent_step", "", "", [](O& o) -> double& { return o.progress.percent_step; }));
  return f;
}

}  // namespace

const std::vector<TrainOptionField>& TrainOptionFields() {
  static const std::vector<TrainOptionField> fields = MakeFields();
  return fields;
}

Json TrainOptions::ToJson() const {
  Json j = Json::object();
  for (const TrainOptionField& f : TrainOptionFields()) {
    Json* cur = &j;
    for (const std::string& k : SplitKey(f.key)) cur = &(*cur)[k];
    *cur = ValueOf(f, *this);
  }
  return j;
}

TrainOptions TrainOptions::FromJson(const Json& j, const std::string& where) {
  TRIPOSE_CHECK(j.is_object(), where << ": training options must be a JSON object");
  TrainOptions o;
  for (const TrainOptionField& f : TrainOptionFields()) {
    const Json* v = Find(j, f.key);
    if (!v && !f.legacy.is_null()) v = &f.legacy;  // a file of an earlier version
    if (!v) {
      TRIPOSE_CHECK(!f.required, where << ": bad training options (no '" << f.key << "')");
      continue;
    }
    try {
      SetFrom(f, *v, &o, where);
    } catch (const Json::exception& e) {
      TRIPOSE_FAIL(where << ": bad training options ('" << f.key << "': " << e.what() << ")");
    }
  }
  return o;
}

std::string ResumeMismatch(const Json& was, const TrainOptions& now) {
  for (const TrainOptionField& f : TrainOptionFields()) {
    if (!f.resume_invariant) continue;
    const Json* w = Find(was, f.key);
    const Json before = w ? *w : f.legacy;
    const Json after = ValueOf(f, now);
    if (before != after) return "was trained with " + f.key + " = " + before.dump() + ", now " + after.dump();
  }
  return "";
}

}  // namespace tripose
