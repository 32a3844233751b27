// Data-parallel training on c10d: a process group (TCPStore rendezvous +
// ProcessGroupGloo on the CPU, ProcessGroupNCCL on CUDA when LibTorch has it)
// and bucketed gradient all-reduce.
//
// Every rank runs the same program on its shard of each global batch; the
// collectives below must be called by every rank in the same order.
//
// Exactness of the gradient (learn/trainer.cc): each loss term is a ratio
// S / C (a sum over the batch over a count of valid joints or samples). The
// ranks first all-reduce their counts, so each rank's loss is
// S_r / C_global; the sum over ranks of those gradients is then the gradient
// of S_global / C_global, the loss of one process on the whole batch, even
// when the shards hold different numbers of valid joints (plain gradient
// averaging, as in torch DDP, is exact only for equal counts).
//
// Built only when CMake finds c10d and Gloo in LibTorch (TRIPOSE_HAVE_C10D);
// otherwise Communicator::Create throws a clear error and HaveC10d() is false.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <torch/types.h>

#include "tripose/core/distributed_env.h"

namespace tripose {

// True when this build can create process groups (c10d TCPStore + Gloo).
bool HaveC10d();
// True when this build also has ProcessGroupNCCL (a CUDA LibTorch with NCCL).
bool HaveNccl();

struct CommunicatorOptions {
  std::string backend = "auto";  // gloo | nccl | auto (nccl for a cuda device when available, else gloo)
  double timeout_s = 1800;       // rendezvous and per-collective timeout, seconds
  double bucket_mb = 25;         // gradient bucket size, MiB (torch DDP's default)
  void Check() const;
};

// One rank's membership of a process group.
class Communicator {
 public:
  // Joins the group described by env: rank 0 serves a TCPStore at
  // master_addr:master_port, every rank connects to it, then the backend
  // connects the ranks (Gloo over TCP: loopback when master_addr is a
  // loopback address, else the interface named by GLOO_SOCKET_IFNAME or the
  // host name's address). `device` picks the backend under "auto". Throws
  // Error when c10d is not built in, or on a rendezvous timeout.
  static std::unique_ptr<Communicator> Create(const DistributedEnv& env, const CommunicatorOptions& options,
                                              const torch::Device& device = torch::kCPU);
  ~Communicator();
  Communicator(const Communicator&) = delete;
  Communicator& operator=(const Communicator&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  const std::string& backend() const { return backend_; }
  const CommunicatorOptions& options() const { return options_; }

  // Sums every tensor over the ranks, in place (one collective per tensor,
  // all in flight together). Dense, contiguous tensors.
  void AllreduceSum(std::vector<torch::Tensor>& tensors);
  // Copies root's tensors to every rank, in place.
  void Broadcast(std::vector<torch::Tensor>& tensors, int root = 0);
  // The concatenation along dim 0 of every rank's `local` in rank order; the
  // ranks may hold different numbers of rows (0 included); the other
  // dimensions and the dtype must agree.
  torch::Tensor AllgatherRows(const torch::Tensor& local);
  void Barrier();

  // Runs fn on this rank, then makes every rank agree on the outcome: when
  // fn threw on any rank, every rank throws; the failing rank rethrows its
  // own error, the others throw Error("rank k failed while <what>: <its
  // message>"). Keeps a failure on one rank from leaving the others blocked
  // in the next collective.
  void RunAgreed(const std::string& what, const std::function<void()>& fn);

 private:
  struct Impl;
  Communicator() = default;
  std::unique_ptr<Impl> impl_;
  int rank_ = 0, size_ = 1;
  std::string backend_;
  CommunicatorOptions options_;
  int64_t agreed_calls_ = 0;
};

// Gradient buckets: the parameters' gradients are packed in order into
// flat buffers of about bucket_bytes each (one dtype and device per
// bucket), each buffer is all-reduced (all buckets in flight together), and
// the sums are copied back. Undefined gradients count as zeros (and are set
// to zeros), so every rank reduces the same layout.
class GradientBuckets {
 public:
  GradientBuckets(std::vector<torch::Tensor> params, int64_t bucket_bytes);
  // Replaces each gradient by its sum over the ranks.
  void AllreduceSum(Communicator& comm);
  int64_t num_buckets() const { return static_cast<int64_t>(buckets_.size()); }
  // The parameter indices of each bucket.
  const std::vector<std::vector<size_t>>& buckets() const { return buckets_; }

 private:
  std::vector<torch::Tensor> params_;
  std::vector<std::vector<size_t>> buckets_;
};

}  // namespace tripose
