#include "tripose/learn/distributed.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include <torch/torch.h>

#include "tripose/core/error.h"

#ifdef TRIPOSE_HAVE_C10D
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#ifdef USE_C10D_NCCL
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif
#endif

namespace tripose {

bool HaveC10d() {
#ifdef TRIPOSE_HAVE_C10D
  return true;
#else
  return false;
#endif
}

bool HaveNccl() {
#if defined(TRIPOSE_HAVE_C10D) && defined(USE_C10D_NCCL)
  return true;
#else
  return false;
#endif
}

void CommunicatorOptions::Check() const {
  TRIPOSE_CHECK(backend == "auto" || backend == "gloo" || backend == "nccl",
                "distributed: backend must be auto, gloo or nccl, got '" << backend << "'");
  TRIPOSE_CHECK(timeout_s > 0 && std::isfinite(timeout_s), "distributed: timeout must be positive, got " << timeout_s);
  TRIPOSE_CHECK(bucket_mb > 0 && std::isfinite(bucket_mb),
                "distributed: bucket size must be positive, got " << bucket_mb << " MiB");
}

#ifdef TRIPOSE_HAVE_C10D

struct Communicator::Impl {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroup> group;
};

namespace {

bool IsLoopback(const std::string& addr) { return addr == "localhost" || addr.rfind("127.", 0) == 0 || addr == "::1"; }

void WaitAll(std::vector<c10::intrusive_ptr<c10d::Work>>& works) {
  for (auto& w : works) w->wait();
}

std::string C10dMessage(const std::exception& e) {
  if (auto* c = dynamic_cast<const c10::Error*>(&e)) return c->what_without_backtrace();
  return e.what();
}

}  // namespace

std::unique_ptr<Communicator> Communicator::Create(const DistributedEnv& env, const CommunicatorOptions& options,
                                                   const torch::Device& device) {
  env.Check();
  options.Check();
  std::unique_ptr<Communicator> c(new Communicator());
  c->impl_ = std::make_unique<Impl>();
  c->rank_ = env.rank;
  c->size_ = env.world_size;
  c->options_ = options;
  std::string backend = options.backend;
  if (backend == "auto") backend = device.is_cuda() && HaveNccl() ? "nccl" : "gloo";
  TRIPOSE_CHECK(backend != "nccl" || HaveNccl(),
                "distributed: backend nccl needs a CUDA LibTorch built with NCCL (this build has Gloo only)");
  TRIPOSE_CHECK(backend != "nccl" || device.is_cuda(), "distributed: backend nccl needs --device cuda");
  TRIPOSE_CHECK(backend != "gloo" || !device.is_cuda(),
                "distributed: training on " << device << " needs the nccl backend (Gloo reduces CPU tensors here)");
  c->backend_ = backend;
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(options.timeout_s * 1000));
  try {
    c10d::TCPStoreOptions so;
    so.port = static_cast<uint16_t>(env.master_port);
    so.isServer = env.rank == 0;
    so.numWorkers = static_cast<size_t>(env.world_size);
    so.waitWorkers = true;
    so.timeout = timeout;
    auto tcp = c10::make_intrusive<c10d::TCPStore>(env.master_addr, so);
    c->impl_->store = c10::make_intrusive<c10d::PrefixStore>("tripose", tcp);
    if (backend == "gloo") {
      auto go = c10d::ProcessGroupGloo::Options::create(timeout);
      if (IsLoopback(env.master_addr)) {
        go->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
      } else if (const char* ifname = std::getenv("GLOO_SOCKET_IFNAME"); ifname && *ifname) {
        go->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
      } else {
        go->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
      }
      c->impl_->group = c10::make_intrusive<c10d::ProcessGroupGloo>(c->impl_->store, env.rank, env.world_size, go);
    } else {
#ifdef USE_C10D_NCCL
      auto no = c10d::ProcessGroupNCCL::Options::create();
      no->timeout = timeout;
      c->impl_->group = c10::make_intrusive<c10d::ProcessGroupNCCL>(c->impl_->store, env.rank, env.world_size, no);
#endif
    }
  } catch (const std::exception& e) {
    TRIPOSE_FAIL("distributed: " << env.BriefReport() << ": could not join the process group (" << backend
                                 << "): " << C10dMessage(e));
  }
  return c;
}

Communicator::~Communicator() = default;

void Communicator::AllreduceSum(std::vector<torch::Tensor>& tensors) {
  std::vector<c10::intrusive_ptr<c10d::Work>> works;
  try {
    for (auto& t : tensors) {
      TRIPOSE_CHECK(t.is_contiguous(), "distributed: AllreduceSum needs contiguous tensors");
      std::vector<at::Tensor> one{t};
      works.push_back(impl_->group->allreduce(one, c10d::AllreduceOptions{}));
    }
    WaitAll(works);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    TRIPOSE_FAIL("distributed: rank " << rank_ << ": all-reduce failed (another rank stopped?): " << C10dMessage(e));
  }
}

void Communicator::Broadcast(std::vector<torch::Tensor>& tensors, int root) {
  std::vector<c10::intrusive_ptr<c10d::Work>> works;
  try {
    for (auto& t : tensors) {
      std::vector<at::Tensor> one{t};
      c10d::BroadcastOptions bo;
      bo.rootRank = root;
      works.push_back(impl_->group->broadcast(one, bo));
    }
    WaitAll(works);
  } catch (const std::exception& e) {
    TRIPOSE_FAIL("distributed: rank " << rank_ << ": broadcast failed (another rank stopped?): " << C10dMessage(e));
  }
}

torch::Tensor Communicator::AllgatherRows(const torch::Tensor& local) {
  TRIPOSE_CHECK(local.dim() >= 1, "distributed: AllgatherRows needs a tensor with a row dimension");
  try {
    // Row counts first, then equal-sized padded blocks.
    torch::Tensor n =
        torch::tensor({local.size(0)}, torch::TensorOptions().dtype(torch::kInt64).device(local.device()));
    std::vector<std::vector<at::Tensor>> counts(1);
    for (int r = 0; r < size_; ++r) counts[0].push_back(torch::empty_like(n));
    std::vector<at::Tensor> in{n};
    impl_->group->allgather(counts, in)->wait();
    std::vector<int64_t> rows;
    int64_t most = 0;
    for (const auto& c : counts[0]) {
      rows.push_back(c.to(torch::kCPU).item<int64_t>());
      most = std::max(most, rows.back());
    }
    std::vector<int64_t> shape = local.sizes().vec();
    shape[0] = most;
    torch::Tensor padded = torch::zeros(shape, local.options());
    if (local.size(0) > 0) padded.narrow(0, 0, local.size(0)).copy_(local);
    std::vector<std::vector<at::Tensor>> blocks(1);
    for (int r = 0; r < size_; ++r) blocks[0].push_back(torch::empty_like(padded));
    std::vector<at::Tensor> pin{padded};
    impl_->group->allgather(blocks, pin)->wait();
    std::vector<torch::Tensor> parts;
    for (int r = 0; r < size_; ++r) parts.push_back(blocks[0][r].narrow(0, 0, rows[r]));
    return torch::cat(parts, 0);
  } catch (const std::exception& e) {
    TRIPOSE_FAIL("distributed: rank " << rank_ << ": all-gather failed (another rank stopped?): " << C10dMessage(e));
  }
}

void Communicator::Barrier() {
  try {
    impl_->group->barrier()->wait();
  } catch (const std::exception& e) {
    TRIPOSE_FAIL("distributed: rank " << rank_ << ": barrier failed (another rank stopped?): " << C10dMessage(e));
  }
}

void Communicator::RunAgreed(const std::string& what, const std::function<void()>& fn) {
  const std::string key = "failure/" + std::to_string(agreed_calls_++) + "/";
  std::exception_ptr mine;
  try {
    fn();
  } catch (const std::exception& e) {
    mine = std::current_exception();
    const std::string msg = e.what();
    try {
      impl_->store->set(key + std::to_string(rank_), std::vector<uint8_t>(msg.begin(), msg.end()));
    } catch (const std::exception&) {
      // The flag below still tells the others; they fall back to a generic message.
    }
  }
  torch::Tensor flags = torch::zeros({size_}, torch::kFloat32);
  flags[rank_] = mine ? 1.0f : 0.0f;
  std::vector<torch::Tensor> v{flags};
  AllreduceSum(v);
  if (mine) std::rethrow_exception(mine);
  for (int r = 0; r < size_; ++r) {
    if (flags[r].item<float>() == 0) continue;
    std::string msg = "(no message)";
    try {
      const auto bytes = impl_->store->get(key + std::to_string(r));
      msg.assign(bytes.begin(), bytes.end());
    } catch (const std::exception&) {
    }
    TRIPOSE_FAIL("rank " << r << " failed while " << what << ": " << msg);
  }
}

#else  // !TRIPOSE_HAVE_C10D

struct Communicator::Impl {};

std::unique_ptr<Communicator> Communicator::Create(const DistributedEnv& env, const CommunicatorOptions& options,
                                                   const torch::Device&) {
  env.Check();
  options.Check();
  TRIPOSE_FAIL(
      "distributed: this build has no c10d process groups (LibTorch without distributed support, or "
      "the Gloo headers are missing: install libgloo-dev and reconfigure); run with one process");
}
Communicator::~Communicator() = default;
void Communicator::AllreduceSum(std::vector<torch::Tensor>&) {}
void Communicator::Broadcast(std::vector<torch::Tensor>&, int) {}
torch::Tensor Communicator::AllgatherRows(const torch::Tensor& local) { return local; }
void Communicator::Barrier() {}
void Communicator::RunAgreed(const std::string&, const std::function<void()>& fn) { fn(); }

#endif  // TRIPOSE_HAVE_C10D

GradientBuckets::GradientBuckets(std::vector<torch::Tensor> params, int64_t bucket_bytes) : params_(std::move(params)) {
  TRIPOSE_CHECK(bucket_bytes > 0, "distributed: bucket size must be positive, got " << bucket_bytes << " bytes");
  int64_t bytes = 0;
  for (size_t i = 0; i < params_.size(); ++i) {
    const torch::Tensor& p = params_[i];
    const int64_t b = p.numel() * static_cast<int64_t>(p.element_size());
    const bool fits = !buckets_.empty() && bytes + b <= bucket_bytes &&
                      params_[buckets_.back().front()].scalar_type() == p.scalar_type() &&
                      params_[buckets_.back().front()].device() == p.device();
    if (!fits) {
      buckets_.emplace_back();
      bytes = 0;
    }
    buckets_.back().push_back(i);
    bytes += b;
  }
}

void GradientBuckets::AllreduceSum(Communicator& comm) {
  std::vector<torch::Tensor> flat;
  torch::NoGradGuard no_grad;
  for (const auto& bucket : buckets_) {
    std::vector<torch::Tensor> parts;
    for (size_t i : bucket) {
      torch::Tensor& p = params_[i];
      if (!p.mutable_grad().defined()) p.mutable_grad() = torch::zeros_like(p);
      parts.push_back(p.grad().reshape({-1}));
    }
    flat.push_back(torch::cat(parts).contiguous());
  }
  comm.AllreduceSum(flat);
  for (size_t k = 0; k < buckets_.size(); ++k) {
    int64_t offset = 0;
    for (size_t i : buckets_[k]) {
      torch::Tensor& p = params_[i];
      const int64_t n = p.numel();
      p.mutable_grad().copy_(flat[k].narrow(0, offset, n).view_as(p));
      offset += n;
    }
  }
}

}  // namespace tripose
