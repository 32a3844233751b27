#include "tripose/learn/checkpoint.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include "tripose/core/digest.h"
#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/learn/checkpoint_archive.h"

namespace tripose {

namespace {

constexpr const char* kCheckpointFormat = "tripose-checkpoint";
constexpr int kCheckpointVersion = 2;  // 2: the framed file (checkpoint container below)
const double kNaN = std::numeric_limits<double>::quiet_NaN();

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

}  // namespace

std::string SerializeCheckpoint(const CheckpointNets& nets, const RunState& st, const TrainOptions& o,
                                const Json& extra) {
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
  meta["modules"] = nets.opt ? Json::array({"model", "optimizer"}) : Json::array({"model"});
  if (!nets.opt) meta["packed"] = true;  // weights and options only (PackLifter): infers, never resumes
  for (auto it = extra.begin(); it != extra.end(); ++it) meta[it.key()] = it.value();
  ar.write("meta", c10::IValue(meta.dump()));
  auto sub = [&](const char* key, const std::function<void(torch::serialize::OutputArchive&)>& fn) {
    torch::serialize::OutputArchive a;
    fn(a);
    ar.write(key, a);
  };
  sub("model", [&](auto& a) { nets.lifter->save(a); });
  if (nets.opt) sub("optimizer", [&](auto& a) { nets.opt->save(a); });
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

// The checkpoint container: "TPCKPT02", the payload's size and its FNV-1a
// 64-bit hash (both little-endian uint64), then the LibTorch archive. The
// hash is checked before LibTorch parses anything: its archive reader trusts
// its input (a fuzzed archive crashed Debian's LibTorch 1.13 inside the
// TorchScript type parser), so a truncated or corrupted file must be stopped
// here.
namespace {
constexpr char kCheckpointMagic[8] = {'T', 'P', 'C', 'K', 'P', 'T', '0', '2'};
constexpr size_t kCheckpointHeader = 24;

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
  PutU64(Fnv1a64Of(archive.data(), archive.size()), &out[16]);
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
  TRIPOSE_CHECK(GetU64(&bytes[16]) == Fnv1a64Of(bytes.data() + kCheckpointHeader, size),
                path << ": not a complete tripose checkpoint (checksum mismatch: the file is corrupt)");
  return bytes.substr(kCheckpointHeader);
}

void AsCheckpointError(const std::string& path, const std::string& what, const std::function<void()>& f) {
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
                 const torch::Device& device) {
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

void RestoreCpuGeneratorState(torch::serialize::InputArchive& ar, const std::string& path) {
  torch::Tensor rng;
  bool has_rng = false;
  AsCheckpointError(path, "checkpoint generator state is corrupt", [&] { has_rng = ar.try_read("rng_cpu", rng); });
  TRIPOSE_CHECK(has_rng, path << ": checkpoint has no generator state");
  SetCpuGeneratorState(rng.to(torch::kCPU));
}

void WriteCheckpointFiles(const std::string& out_dir, const std::string& bytes, bool best) {
  const std::string last = JoinPath(out_dir, "last.pt"), prev = JoinPath(out_dir, "last.prev.pt");
  if (PathExists(last)) std::rename(last.c_str(), prev.c_str());
  WriteFileAtomic(last, bytes);
  if (best) WriteFileAtomic(JoinPath(out_dir, "best.pt"), bytes);
}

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

}  // namespace tripose
