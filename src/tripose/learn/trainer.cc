#include "tripose/learn/trainer.h"

#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <limits>
#include <sstream>

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/learn/camnet.h"
#include "tripose/learn/critic.h"
#include "tripose/learn/distributed.h"
#include "tripose/learn/losses.h"
#include "tripose/learn/threading.h"

namespace tripose {

namespace {

constexpr int J = kNumJoints;
constexpr const char* kCheckpointFormat = "tripose-checkpoint";
constexpr int kCheckpointVersion = 2;  // 2: the framed file (checkpoint container below)
const double kNaN = std::numeric_limits<double>::quiet_NaN();

std::atomic<bool> g_stop_signal{false};
std::atomic<int> g_signals{0};

void OnStopSignal(int sig) {
  g_stop_signal.store(true);
  if (g_signals.fetch_add(1) >= 1) ::signal(sig, SIG_DFL);
}

// The options whose change makes a resumed run a different run.
const std::vector<std::string>& ResumeInvariantKeys() {
  static const std::vector<std::string> keys = {"mode",        "model",         "batch",
                                                "lr",          "lr_decay",      "seed",
                                                "weights",     "n_critic",      "critic_lr",
                                                "critic_clip", "critic_hidden", "critic_window",
                                                "unpaired",    "camnet_hidden", "max_steps_per_epoch"};
  return keys;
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

double JsonNumberOr(const Json& j, const char* key, double fallback) {
  auto it = j.find(key);
  return (it != j.end() && it->is_number()) ? it->get<double>() : fallback;
}

torch::Tensor CpuGeneratorState() {
  auto gen = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(gen.mutex());
  return gen.get_state();
}

void SetCpuGeneratorState(const torch::Tensor& state) {
  auto gen = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(gen.mutex());
  gen.set_state(state);
}

// The mutable state of a training run that checkpoints carry.
struct RunState {
  int64_t epoch = 0;          // epochs completed
  int64_t step_in_epoch = 0;  // steps of epoch `epoch` done
  int64_t global_step = 0;
  double best_val = kNaN;
  int64_t best_epoch = 0;
  double epoch_loss_sum = 0;  // over the steps of epoch `epoch` done so far
  int64_t epoch_loss_n = 0;
};

struct Nets {
  std::shared_ptr<LifterImpl> lifter;
  std::unique_ptr<torch::optim::Adam> opt;
  CamNet camnet{nullptr};
  std::unique_ptr<torch::optim::Adam> camnet_opt;
  Critic critic{nullptr};
  std::unique_ptr<torch::optim::SGD> critic_opt;
};

std::string SerializeCheckpoint(const Nets& nets, const RunState& st, const TrainOptions& o) {
  torch::serialize::OutputArchive ar;
  Json meta;
  meta["format"] = kCheckpointFormat;
  meta["version"] = kCheckpointVersion;
  meta["epoch"] = st.epoch;
  meta["step_in_epoch"] = st.step_in_epoch;
  meta["global_step"] = st.global_step;
  meta["best_val_mpjpe_mm"] = std::isfinite(st.best_val) ? Json(st.best_val) : Json(nullptr);
  meta["best_epoch"] = st.best_epoch;
  meta["epoch_loss_sum"] = st.epoch_loss_sum;
  meta["epoch_loss_n"] = st.epoch_loss_n;
  meta["options"] = o.ToJson();
  meta["modules"] = Json::array({"model", "optimizer"});
  ar.write("meta", c10::IValue(meta.dump()));
  auto sub = [&](const char* key, const std::function<void(torch::serialize::OutputArchive&)>& fn) {
    torch::serialize::OutputArchive a;
    fn(a);
    ar.write(key, a);
  };
  sub("model", [&](auto& a) { nets.lifter->save(a); });
  sub("optimizer", [&](auto& a) { nets.opt->save(a); });
  if (nets.camnet) {
    sub("camnet", [&](auto& a) { nets.camnet->save(a); });
    sub("camnet_optimizer", [&](auto& a) { nets.camnet_opt->save(a); });
  }
  if (nets.critic) {
    sub("critic", [&](auto& a) { nets.critic->save(a); });
    sub("critic_optimizer", [&](auto& a) { nets.critic_opt->save(a); });
  }
  ar.write("rng_cpu", CpuGeneratorState());
  std::ostringstream os;
  ar.save_to(os);
  return FrameCheckpoint(os.str());
}

}  // namespace

// The checkpoint container: "TPCKPT02", the payload's size and its FNV-1a
// 64-bit hash (both little-endian uint64), then the LibTorch archive. The
// hash is checked before LibTorch parses anything: its archive reader trusts
// its input (a fuzzed archive crashed Debian's LibTorch 1.13 inside the
// TorchScript type parser), so a truncated or corrupted file must be stopped
// here.
namespace {
constexpr char kCheckpointMagic[8] = {'T', 'P', 'C', 'K', 'P', 'T', '0', '2'};
constexpr size_t kCheckpointHeader = 24;

uint64_t Fnv1a64(const char* data, size_t n) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(data[i]);
    h *= 0x100000001b3ull;
  }
  return h;
}

void PutU64(uint64_t v, char* out) {
  for (int i = 0; i < 8; ++i) out[i] = static_cast<char>((v >> (8 * i)) & 0xff);
}

uint64_t GetU64(const char* in) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(static_cast<unsigned char>(in[i])) << (8 * i);
  return v;
}
}  // namespace

std::string FrameCheckpoint(const std::string& archive) {
  std::string out(kCheckpointHeader, '\0');
  std::copy(kCheckpointMagic, kCheckpointMagic + 8, out.begin());
  PutU64(archive.size(), &out[8]);
  PutU64(Fnv1a64(archive.data(), archive.size()), &out[16]);
  return out + archive;
}

std::string UnframeCheckpoint(const std::string& bytes, const std::string& path) {
  TRIPOSE_CHECK(!bytes.empty(), path << ": not a complete tripose checkpoint (empty file)");
  if (bytes.size() >= 4 && bytes.compare(0, 4, "PK\x03\x04", 4) == 0)
    TRIPOSE_FAIL(path << ": a bare LibTorch archive, not a tripose checkpoint (tripose before checkpoint version 2 "
                         "wrote these; train afresh)");
  const size_t m = std::min<size_t>(bytes.size(), 8);
  TRIPOSE_CHECK(std::equal(bytes.begin(), bytes.begin() + m, kCheckpointMagic),
                path << ": not a tripose checkpoint (no TPCKPT02 header)");
  TRIPOSE_CHECK(bytes.size() >= kCheckpointHeader,
                path << ": not a complete tripose checkpoint (" << bytes.size() << " bytes, shorter than its header)");
  const uint64_t size = GetU64(&bytes[8]);
  TRIPOSE_CHECK(size == bytes.size() - kCheckpointHeader, path << ": not a complete tripose checkpoint ("
                                                               << bytes.size() - kCheckpointHeader << " of " << size
                                                               << " payload bytes: truncated or overwritten)");
  TRIPOSE_CHECK(GetU64(&bytes[16]) == Fnv1a64(bytes.data() + kCheckpointHeader, size),
                path << ": not a complete tripose checkpoint (checksum mismatch: the file is corrupt)");
  return bytes.substr(kCheckpointHeader);
}

namespace {

// LibTorch's readers throw c10::Error, but also torch::jit::ErrorReport (a
// corrupt code/ record), std::out_of_range and others: every exception but
// tripose's own becomes one Error naming the checkpoint.
template <class F>
void AsCheckpointError(const std::string& path, const std::string& what, F&& f) {
  try {
    f();
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    // c10::Error's what() carries a backtrace; keep its first line of text.
    const auto* c10e = dynamic_cast<const c10::Error*>(&e);
    std::string msg = c10e ? c10e->what_without_backtrace() : e.what();
    for (char& c : msg)
      if (c == '\n') c = ' ';
    if (msg.size() > 160) msg = msg.substr(0, 160) + "...";
    TRIPOSE_FAIL(path << ": " << what << " (LibTorch: " << msg << ")");
  }
}

// Loads the archive of a checkpoint; every failure becomes one clear Error.
void LoadArchive(const std::string& path, torch::serialize::InputArchive* ar, CheckpointInfo* info,
                 const torch::Device& device = torch::kCPU) {
  TRIPOSE_CHECK(PathExists(path), path << ": checkpoint not found");
  const std::string bytes = UnframeCheckpoint(ReadFile(path), path);
  c10::IValue meta_value;
  bool has_meta = false;
  AsCheckpointError(
      path, "not a complete tripose checkpoint (truncated or corrupt, " + std::to_string(bytes.size()) + " bytes)",
      [&] {
        std::istringstream is(bytes);
        ar->load_from(is, device);
        has_meta = ar->try_read("meta", meta_value) && meta_value.isString();
      });
  TRIPOSE_CHECK(has_meta, path << ": not a tripose checkpoint (no 'meta' record)");
  const Json meta = ParseJson(meta_value.toStringRef(), path + " meta");
  TRIPOSE_CHECK(meta.is_object(), path << ": not a tripose checkpoint (its 'meta' record is not a JSON object)");
  const std::string format =
      meta.contains("format") && meta["format"].is_string() ? meta["format"].get<std::string>() : std::string();
  TRIPOSE_CHECK(format == kCheckpointFormat, path << ": not a tripose checkpoint (format '" << format << "')");
  TRIPOSE_CHECK(
      meta.contains("version") && meta["version"].is_number_integer() &&
          meta["version"].get<int64_t>() == kCheckpointVersion,
      path << ": unsupported checkpoint version " << (meta.contains("version") ? meta["version"].dump() : "(none)"));
  info->path = path;
  // Counts must be non-negative integers; a meta record of the wrong shape is
  // an Error, never a JSON library exception.
  auto count = [&](const char* key, bool required) -> int64_t {
    if (!meta.contains(key) && !required) return 0;
    TRIPOSE_CHECK(meta.contains(key) && meta[key].is_number_integer() && meta[key].get<int64_t>() >= 0,
                  path << ": not a tripose checkpoint (meta '" << key << "' is missing or not a count)");
    return meta[key].get<int64_t>();
  };
  info->epoch = count("epoch", true);
  info->step_in_epoch = count("step_in_epoch", true);
  info->global_step = count("global_step", true);
  info->best_val_mpjpe_mm = JsonNumberOr(meta, "best_val_mpjpe_mm", kNaN);
  info->best_epoch = count("best_epoch", false);
  info->epoch_loss_sum = JsonNumberOr(meta, "epoch_loss_sum", 0.0);
  info->epoch_loss_n = count("epoch_loss_n", false);
  info->options = RequireField(meta, "options", path + " meta");
  TRIPOSE_CHECK(info->options.is_object(), path << ": not a tripose checkpoint (meta 'options' is not an object)");
}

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

void WriteCheckpointFiles(const std::string& out_dir, const std::string& bytes, bool best) {
  const std::string last = JoinPath(out_dir, "last.pt"), prev = JoinPath(out_dir, "last.prev.pt");
  if (PathExists(last)) std::rename(last.c_str(), prev.c_str());
  WriteFileAtomic(last, bytes);
  if (best) WriteFileAtomic(JoinPath(out_dir, "best.pt"), bytes);
}

// metrics.jsonl lines kept in memory and rewritten atomically.
struct MetricsLog {
  std::string path;
  std::vector<std::string> lines;
  void Add(const Json& j) { lines.push_back(j.dump()); }
  void Flush() const {
    std::string all;
    for (const auto& l : lines) all += l + "\n";
    WriteFileAtomic(path, all);
  }
  // Keeps the lines of steps <= global_step (after a resume).
  void LoadUpTo(int64_t global_step) {
    lines.clear();
    if (!PathExists(path)) return;
    std::istringstream is(ReadFile(path));
    std::string line;
    while (std::getline(is, line)) {
      if (line.empty()) continue;
      Json j;
      try {
        j = Json::parse(line);
      } catch (const Json::exception&) {
        continue;
      }
      if (j.is_object() && j.contains("step") && j["step"].is_number() && j["step"].get<int64_t>() <= global_step)
        lines.push_back(line);
    }
  }
};

}  // namespace

// ---------------------------------------------------------------------------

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
  progress.Check();
}

Json TrainOptions::ToJson() const {
  Json j;
  j["mode"] = TrainModeName(mode);
  j["model"] = {{"kind", LifterKindName(model.kind)},
                {"window", model.window},
                {"hidden", model.hidden},
                {"num_blocks", model.num_blocks},
                {"dropout", model.dropout}};
  j["epochs"] = epochs;
  j["batch"] = batch;
  j["lr"] = lr;
  j["lr_decay"] = lr_decay;
  j["seed"] = seed;
  j["threads"] = threads;
  j["device"] = device;
  j["weights"] = {{"triang", weights.triang}, {"reproj", weights.reproj}, {"adversarial", weights.adversarial}};
  j["n_critic"] = n_critic;
  j["critic_lr"] = critic_lr;
  j["critic_clip"] = critic_clip;
  j["critic_hidden"] = critic_hidden;
  j["critic_window"] = critic_window;
  j["unpaired"] = {{"pitch_min_deg", unpaired.pitch_min_deg}, {"pitch_max_deg", unpaired.pitch_max_deg}};
  j["camnet_hidden"] = camnet_hidden;
  j["max_steps_per_epoch"] = max_steps_per_epoch;
  j["checkpoint_every"] = checkpoint_every;
  j["log_every"] = log_every;
  j["val_batch"] = val_batch;
  j["out_dir"] = out_dir;
  j["resume"] = resume;
  j["progress"] = {{"style", ProgressStyleName(progress.style)}, {"percent_step", progress.percent_step}};
  return j;
}

TrainOptions TrainOptions::FromJson(const Json& j, const std::string& where) {
  TRIPOSE_CHECK(j.is_object(), where << ": training options must be a JSON object");
  TrainOptions o;
  try {
    o.mode = ParseTrainMode(j.at("mode").get<std::string>());
    const Json& m = j.at("model");
    o.model.kind = ParseLifterKind(m.at("kind").get<std::string>(), where + " model.kind");
    o.model.window = m.at("window").get<int64_t>();
    o.model.hidden = m.at("hidden").get<int64_t>();
    o.model.num_blocks = m.value("num_blocks", o.model.num_blocks);
    o.model.dropout = m.value("dropout", o.model.dropout);
    o.epochs = j.value("epochs", o.epochs);
    o.batch = j.value("batch", o.batch);
    o.lr = j.value("lr", o.lr);
    o.lr_decay = j.value("lr_decay", o.lr_decay);
    o.seed = j.value("seed", o.seed);
    o.threads = j.value("threads", o.threads);
    o.device = j.value("device", o.device);
    if (j.contains("weights")) {
      o.weights.triang = j["weights"].value("triang", o.weights.triang);
      o.weights.reproj = j["weights"].value("reproj", o.weights.reproj);
      o.weights.adversarial = j["weights"].value("adversarial", o.weights.adversarial);
    }
    o.n_critic = j.value("n_critic", o.n_critic);
    o.critic_lr = j.value("critic_lr", o.critic_lr);
    o.critic_clip = j.value("critic_clip", o.critic_clip);
    o.critic_hidden = j.value("critic_hidden", o.critic_hidden);
    o.critic_window = j.value("critic_window", o.critic_window);
    if (j.contains("unpaired")) {
      o.unpaired.pitch_min_deg = j["unpaired"].value("pitch_min_deg", o.unpaired.pitch_min_deg);
      o.unpaired.pitch_max_deg = j["unpaired"].value("pitch_max_deg", o.unpaired.pitch_max_deg);
    }
    o.camnet_hidden = j.value("camnet_hidden", o.camnet_hidden);
    o.max_steps_per_epoch = j.value("max_steps_per_epoch", o.max_steps_per_epoch);
    o.checkpoint_every = j.value("checkpoint_every", o.checkpoint_every);
    o.log_every = j.value("log_every", o.log_every);
    o.val_batch = j.value("val_batch", o.val_batch);
    o.out_dir = j.value("out_dir", o.out_dir);
    o.resume = j.value("resume", o.resume);
    if (j.contains("progress")) {
      o.progress.style = ParseProgressStyle(j["progress"].value("style", std::string("auto")), where);
      o.progress.percent_step = j["progress"].value("percent_step", o.progress.percent_step);
    }
  } catch (const Json::exception& e) {
    TRIPOSE_FAIL(where << ": bad training options (" << e.what() << ")");
  }
  return o;
}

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

bool StopSignalReceived() { return g_stop_signal.load(); }
void ClearStopSignal() {
  g_stop_signal.store(false);
  g_signals.store(0);
}

void InstallStopSignalHandlers() {
  struct sigaction sa = {};
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

// ---------------------------------------------------------------------------

CheckpointInfo ReadCheckpointInfo(const std::string& path) {
  torch::serialize::InputArchive ar;
  CheckpointInfo info;
  LoadArchive(path, &ar, &info);
  // Every record must be present: read the model and optimiser sub-archives.
  torch::serialize::InputArchive sub;
  for (const char* key : {"model", "optimizer"}) {
    bool found = false;
    AsCheckpointError(path, std::string("not a complete tripose checkpoint (record '") + key + "' is corrupt)",
                      [&] { found = ar.try_read(key, sub); });
    TRIPOSE_CHECK(found, path << ": not a complete tripose checkpoint (no '" << key << "' record)");
  }
  torch::Tensor rng;
  bool has_rng = false;
  AsCheckpointError(path, "not a complete tripose checkpoint (generator state is corrupt)",
                    [&] { has_rng = ar.try_read("rng_cpu", rng); });
  TRIPOSE_CHECK(has_rng, path << ": not a complete tripose checkpoint (no generator state)");
  return info;
}

CheckpointInfo FindResumeCheckpoint(const std::string& model_dir, std::vector<std::string>* skipped) {
  std::vector<CheckpointInfo> ok;
  std::vector<std::string> bad;
  for (const char* name : {"last.pt", "last.prev.pt", "best.pt"}) {
    const std::string p = JoinPath(model_dir, name);
    if (!PathExists(p)) continue;
    try {
      ok.push_back(ReadCheckpointInfo(p));
    } catch (const Error& e) {
      bad.push_back(e.what());
    }
  }
  if (skipped) *skipped = bad;
  if (ok.empty()) {
    std::ostringstream ss;
    for (const auto& b : bad) ss << "; " << b;
    TRIPOSE_FAIL(model_dir << ": no complete checkpoint to resume from (looked for last.pt, last.prev.pt, best.pt"
                           << ss.str() << ")");
  }
  // Highest step first; on a tie the earlier candidate (last.pt) wins.
  return *std::max_element(ok.begin(), ok.end(), [](const CheckpointInfo& a, const CheckpointInfo& b) {
    return a.global_step < b.global_step;
  });
}

LoadedLifter LoadLifter(const std::string& model_dir, const std::string& which) {
  std::string path;
  if (which == "best") {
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
  PoseErrorSummary Validate();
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
  Nets nets_;
  RunState st_;
  MetricsLog log_;
  Communicator* comm_ = nullptr;
  int rank_ = 0, world_ = 1;
  std::unique_ptr<GradientBuckets> buckets_;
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
  if (in_.val)
    TRIPOSE_CHECK(in_.val->window() == want,
                  m << ": the validation windows have " << in_.val->window() << " frames, the model needs " << want);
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
  const Json now = o_.ToJson();
  for (const auto& key : ResumeInvariantKeys()) {
    const Json was = info.options.contains(key) ? info.options[key] : Json(nullptr);
    TRIPOSE_CHECK(was == now[key], info.path << ": was trained with " << key << " = " << was.dump() << ", now "
                                             << now[key].dump() << "; resume with the same value or train afresh");
  }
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
  torch::Tensor rng;
  bool has_rng = false;
  AsCheckpointError(info.path, "checkpoint generator state is corrupt", [&] { has_rng = ar.try_read("rng_cpu", rng); });
  TRIPOSE_CHECK(has_rng, info.path << ": checkpoint has no generator state");
  SetCpuGeneratorState(rng.to(torch::kCPU));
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
  WindowBatch b = d.Batch(indices);
  auto dev = [&](const torch::Tensor& t) { return t.defined() ? t.to(device_) : t; };
  nets_.lifter->train();
  torch::Tensor pred = nets_.lifter->forward(dev(b.kp2d));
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
      t.push_back(
          {"l_r", o_.weights.reproj,
           ReprojectionLossParts(pred, dev(b.views2d), dev(b.rot_i_to_v), dev(b.view_present), dev(b.views_mask))});
      break;
    case TrainMode::kMv:
      t.push_back({"l_t", o_.weights.triang, TriangulationLossParts(pred, dev(b.target3d), dev(b.target_mask))});
      t.push_back(
          {"l_r", o_.weights.reproj,
           ReprojectionLossParts(pred, dev(b.views2d), dev(b.rot_i_to_v), dev(b.view_present), dev(b.views_mask))});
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
      t.push_back({"l_r", o_.weights.reproj,
                   ReprojectionLossParts(pred, dev(b.views2d), rot, dev(b.view_present), dev(b.views_mask))});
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
      torch::Tensor own_mask = dev(b.kp2d_mask).select(1, h).unsqueeze(1);  // (B,1,17)
      torch::Tensor own_present = dev(b.view_present).gather(1, idx);       // (B,1)
      torch::Tensor eye = torch::eye(3, pred.options()).expand({B, 1, 3, 3});
      t.push_back({"l_r", o_.weights.reproj, ReprojectionLossParts(pred, own2d, eye, own_present, own_mask)});
      // Fake motion: the lifter on consecutive frames around the first
      // ceil(B / L) samples of the batch.
      const int64_t L = o_.critic_window;
      const int64_t n = std::max<int64_t>(1, (B + L - 1) / L);
      std::vector<int64_t> sub(indices.begin(), indices.begin() + std::min<int64_t>(n, B));
      torch::Tensor win = dev(d.ConsecutiveWindows(sub, L));
      const int64_t m = static_cast<int64_t>(sub.size());
      torch::Tensor fake = nets_.lifter->forward(win.view({m * L, d.window(), J, 2})).view({m, L, J, 3});
      fake = fake - fake.narrow(2, 0, 1);
      // The unpaired poses of this step depend only on (seed, step).
      SplitMix64 rng(o_.seed * 0xD1B54A32D192ED03ull + static_cast<uint64_t>(st_.global_step) + 17);
      torch::Tensor critic_loss;
      nets_.critic->train();
      for (int64_t k = 0; k < o_.n_critic; ++k) {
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

PoseErrorSummary Trainer::Validate() {
  const WindowDataset& v = *in_.val;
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
    chunks.push_back(nets_.lifter->forward(v.Windows(idx).to(device_)).to(torch::kFloat32));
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
    log_.path = JoinPath(o_.out_dir, "metrics.jsonl");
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
    if (in_.val) rec.val = Validate();
    rec.best = in_.val && std::isfinite(rec.val.mpjpe_mm) && !(rec.val.mpjpe_mm >= st_.best_val);
    if (rec.best) {
      st_.best_val = rec.val.mpjpe_mm;
      st_.best_epoch = rec.epoch;
    }
    rec.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    char suffix[128];
    if (in_.val)
      std::snprintf(suffix, sizeof suffix, "loss %.5g  val MPJPE %.1f mm (%s)", rec.train_loss, rec.val.mpjpe_mm,
                    r.val_reference.c_str());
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
    log_.Add(line);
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
  std::vector<float> xy, mask;
  NormalizeKeypoints(kp, width, height, &xy, &mask);
  LiftResult r;
  r.pose3d_cam = JointArray(F, J, 3, std::numeric_limits<float>::quiet_NaN());
  torch::NoGradGuard no_grad;
  const auto t0 = std::chrono::steady_clock::now();
  for (int64_t b = 0; b < F; b += options.batch) {
    const int64_t e = std::min(F, b + options.batch);
    torch::Tensor x = MakeWindows(xy, F, b, e, T).to(device);
    torch::Tensor p = lifter.model->forward(x);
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
