// Data-parallel `tripose train --nproc N` (learn/distributed.h, pipeline/launch.h):
// real worker processes of the tripose binary on loopback.
#ifdef TRIPOSE_HAVE_TORCH

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <sstream>

#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/joint_array.h"
#include "tripose/core/json.h"
#include "tripose/learn/distributed.h"
#include "tripose/learn/tiny_capture_testing.h"
#include "tripose/learn/trainer.h"
#include "tripose/pipeline/infer.h"
#include "tripose/pipeline/train.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

class TrainParallelTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = "/tmp/tripose_train_parallel_test_" + std::to_string(::getpid());
    fs::remove_all(root_);
    paths_ = testing::WriteTinyCapture(JoinPath(root_, "data"));
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }

  void SetUp() override {
    exe_ = JoinPath(TRIPOSE_BINARY_DIR, "tripose");
    if (!PathExists(exe_)) GTEST_SKIP() << "the tripose binary is not built: " << exe_;
    if (!HaveC10d()) GTEST_SKIP() << "this build has no c10d process groups";
  }

  // `tripose train` with the tiny GRU run's flags, `extra` ("--flag value"
  // pairs) replacing or adding flags (an empty value drops the flag); returns
  // the exit status, stderr in *err.
  int Train(const std::string& out, const std::vector<std::string>& extra, std::string* err) const {
    std::vector<std::pair<std::string, std::string>> flags = {{"--capture", paths_.capture},
                                                              {"--triangulation", paths_.triangulation},
                                                              {"--train-seqs", "s0,s1"},
                                                              {"--val-seqs", "s2"},
                                                              {"--mode", "mv"},
                                                              {"--model", "gru"},
                                                              {"--window", "9"},
                                                              {"--hidden", "32"},
                                                              {"--blocks", "1"},
                                                              {"--epochs", "2"},
                                                              {"--batch", "32"},
                                                              {"--seed", "4"},
                                                              {"--threads", "1"},
                                                              {"--log-every", "1"},
                                                              {"--progress", "silent"},
                                                              {"--out", JoinPath(root_, out)}};
    for (size_t i = 0; i + 1 < extra.size(); i += 2) {
      auto it = std::find_if(flags.begin(), flags.end(), [&](const auto& f) { return f.first == extra[i]; });
      if (it != flags.end())
        it->second = extra[i + 1];
      else
        flags.emplace_back(extra[i], extra[i + 1]);
    }
    std::vector<std::string> args = {exe_, "train"};
    for (const auto& [k, v] : flags)
      if (!v.empty()) args.insert(args.end(), {k, v});
    const std::string err_path = JoinPath(root_, out + ".stderr");
    const pid_t pid = ::fork();
    if (pid == 0) {
      const int fd = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 2);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(exe_.c_str(), argv.data());
      ::_exit(127);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    *err = PathExists(err_path) ? ReadFile(err_path) : "";
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }

  static std::vector<Json> Lines(const std::string& model_dir, const std::string& kind) {
    std::vector<Json> out;
    std::istringstream is(ReadFile(JoinPath(JoinPath(root_, model_dir), "metrics.jsonl")));
    std::string line;
    while (std::getline(is, line))
      if (!line.empty()) {
        Json j = Json::parse(line);
        if (j["kind"] == kind) out.push_back(j);
      }
    return out;
  }

  static std::vector<torch::Tensor> Params(const std::string& model_dir) {
    std::vector<torch::Tensor> p;
    for (const auto& t : LoadLifter(JoinPath(root_, model_dir), "last").model->parameters()) p.push_back(t.detach());
    return p;
  }

  static double MaxAbsDiff(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
    EXPECT_EQ(a.size(), b.size());
    double m = 0;
    for (size_t i = 0; i < a.size() && i < b.size(); ++i) m = std::max(m, (a[i] - b[i]).abs().max().item<double>());
    return m;
  }

  std::string exe_;
  static std::string root_;
  static testing::TinyCapturePaths paths_;
};

std::string TrainParallelTest::root_;
testing::TinyCapturePaths TrainParallelTest::paths_;

// The equivalence of issue 7: same global batch and seed, 2 processes end
// with the parameters of 1 process and the same loss curve.
TEST_F(TrainParallelTest, TwoProcessesMatchOneProcess) {
  std::string err1, err2;
  ASSERT_EQ(Train("gru_np1", {"--nproc", "1"}, &err1), 0) << err1;
  ASSERT_EQ(Train("gru_np2", {"--nproc", "2"}, &err2), 0) << err2;
  // Rank 1 stays silent; rank 0 says it ran data parallel.
  EXPECT_EQ(err2.find("[rank 1]"), std::string::npos) << err2;
  EXPECT_NE(err2.find("data parallel over 2 processes (gloo"), std::string::npos) << err2;
  const Json opt = ReadJsonFile(JoinPath(JoinPath(root_, "gru_np2"), "options.json"));
  EXPECT_EQ(opt["parallel"]["world_size"], 2);
  EXPECT_EQ(ReadJsonFile(JoinPath(JoinPath(root_, "gru_np1"), "options.json"))["parallel"]["world_size"], 1);

  const auto s1 = Lines("gru_np1", "step"), s2 = Lines("gru_np2", "step");
  ASSERT_EQ(s1.size(), s2.size());
  ASSERT_GE(s1.size(), 10u);
  double worst_loss = 0;
  for (size_t k = 0; k < s1.size(); ++k) {
    const double a = s1[k]["loss"].get<double>(), b = s2[k]["loss"].get<double>();
    worst_loss = std::max(worst_loss, std::abs(a - b) / std::max(1.0, std::abs(a)));
    for (const char* term : {"l_t", "l_r"})
      EXPECT_NEAR(s1[k]["terms"][term].get<double>(), s2[k]["terms"][term].get<double>(), 1e-5) << "step " << k;
  }
  EXPECT_LE(worst_loss, 1e-5);
  const double worst_param = MaxAbsDiff(Params("gru_np1"), Params("gru_np2"));
  EXPECT_LE(worst_param, 1e-5);
  // Validation is sharded and gathered: the same scores.
  const auto e1 = Lines("gru_np1", "epoch"), e2 = Lines("gru_np2", "epoch");
  ASSERT_EQ(e1.size(), 2u);
  ASSERT_EQ(e2.size(), 2u);
  for (size_t k = 0; k < e1.size(); ++k) {
    EXPECT_EQ(e1[k]["val"]["frames"], e2[k]["val"]["frames"]);
    EXPECT_NEAR(e1[k]["val"]["mpjpe_mm"].get<double>(), e2[k]["val"]["mpjpe_mm"].get<double>(), 1e-2);
  }
  std::cout << "[measured] " << s1.size() << " steps: max loss difference (relative) " << worst_loss
            << ", max parameter difference " << worst_param << "\n";
}

// Shards of different sizes (global batch 25: 8 + 8 + 9 samples) and three
// processes: the global-count normalisation keeps the step exact.
TEST_F(TrainParallelTest, UnevenShardsAndThreeProcessesMatchOneProcess) {
  std::string err;
  const std::vector<std::string> flags = {"--batch", "25", "--epochs", "1", "--val-seqs", ""};
  auto with = [&](std::vector<std::string> f, const std::string& n) {
    f.insert(f.end(), {"--nproc", n});
    return f;
  };
  ASSERT_EQ(Train("uneven_np1", with(flags, "1"), &err), 0) << err;
  for (const char* n : {"3"}) {
    const std::string dir = std::string("uneven_np") + n;
    ASSERT_EQ(Train(dir, with(flags, n), &err), 0) << err;
    const auto s1 = Lines("uneven_np1", "step"), sn = Lines(dir, "step");
    ASSERT_EQ(s1.size(), sn.size());
    for (size_t k = 0; k < s1.size(); ++k)
      EXPECT_NEAR(s1[k]["loss"].get<double>(), sn[k]["loss"].get<double>(), 1e-5) << n << " processes, step " << k;
    const double d = MaxAbsDiff(Params("uneven_np1"), Params(dir));
    EXPECT_LE(d, 1e-5) << n << " processes";
    std::cout << "[measured] " << n << " processes, batch 25, " << s1.size() << " steps: max parameter difference " << d
              << "\n";
  }
}

// A run stopped by an error on the workers fails with the worker's message.
TEST_F(TrainParallelTest, AWorkerErrorFailsTheRunWithItsMessage) {
  std::string err;
  const int rc = Train("tcn_bad", {"--nproc", "2", "--model", "tcn", "--batch", "3"}, &err);
  EXPECT_EQ(rc, 1) << err;
  EXPECT_NE(err.find("batch norm needs >= 2 samples per process: batch 3 over 2 processes"), std::string::npos) << err;
  EXPECT_NE(err.find("train --nproc 2: rank "), std::string::npos) << err;
  EXPECT_FALSE(PathExists(JoinPath(JoinPath(root_, "tcn_bad"), "last.pt")));
}

// The TCN's batch norm normalises per shard, so 2 processes only
// approximate 1 process (docs/training.md); the run itself works.
TEST_F(TrainParallelTest, TcnRunsDataParallel) {
  std::string err;
  ASSERT_EQ(Train("tcn_np2", {"--nproc", "2", "--model", "tcn", "--epochs", "1"}, &err), 0) << err;
  const auto steps = Lines("tcn_np2", "step");
  ASSERT_GE(steps.size(), 5u);
  for (const auto& s : steps) EXPECT_TRUE(std::isfinite(s["loss"].get<double>()));
  EXPECT_TRUE(PathExists(JoinPath(JoinPath(root_, "tcn_np2"), "last.pt")));
}

TEST_F(TrainParallelTest, EnvironmentAndNprocTogetherAreRejected) {
  ::setenv("RANK", "0", 1);
  ::setenv("WORLD_SIZE", "2", 1);
  std::string err;
  const int rc = Train("both", {"--nproc", "2"}, &err);
  ::unsetenv("RANK");
  ::unsetenv("WORLD_SIZE");
  EXPECT_EQ(rc, 1);
  EXPECT_NE(err.find("give either --nproc or the environment variables"), std::string::npos) << err;
}

// --device cuda: a clear error without a GPU; with one, training and
// inference run on it (the *_CUDA tests skip without a GPU).
TEST_F(TrainParallelTest, DeviceCudaWithoutAGpuIsAClearError) {
  if (torch::cuda::is_available()) GTEST_SKIP() << "a GPU is present";
  std::string err;
  EXPECT_EQ(Train("cuda_none", {"--device", "cuda"}, &err), 1);
  EXPECT_NE(err.find("train --device cuda: no CUDA device"), std::string::npos) << err;
  // infer --device cuda: the same, on a CPU-trained model.
  ASSERT_EQ(Train("cpu_model", {"--epochs", "1", "--max-steps", "1", "--val-seqs", ""}, &err), 0) << err;
  InferOptions io;
  io.model_dir = JoinPath(root_, "cpu_model");
  io.capture = paths_.capture;
  io.camera = "cam0";
  io.seqs = {"s2"};
  io.device = "cuda";
  io.progress = false;
  io.out_dir = JoinPath(root_, "pred_none");
  try {
    RunInferImpl(io);
    FAIL() << "infer --device cuda ran without a GPU";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("infer --device cuda: no CUDA device"), std::string::npos) << e.what();
  }
}

TEST_F(TrainParallelTest, TrainAndInferOnTheGpu_CUDA) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device";
  std::string err;
  ASSERT_EQ(Train("cuda_one", {"--device", "cuda", "--epochs", "1"}, &err), 0) << err;
  InferOptions io;
  io.model_dir = JoinPath(root_, "cuda_one");
  io.capture = paths_.capture;
  io.camera = "cam0";
  io.seqs = {"s2"};
  io.device = "cuda";
  io.out_dir = JoinPath(root_, "pred_cuda");
  RunInferImpl(io);
  io.device = "cpu";
  io.out_dir = JoinPath(root_, "pred_cpu");
  RunInferImpl(io);
  const JointArray gpu = ReadJointArray(JoinPath(root_, "pred_cuda/s2.npy"));
  const JointArray cpu = ReadJointArray(JoinPath(root_, "pred_cpu/s2.npy"));
  ASSERT_EQ(gpu.data.size(), cpu.data.size());
  double worst = 0;
  for (size_t i = 0; i < gpu.data.size(); ++i) worst = std::max(worst, std::abs(double(gpu.data[i]) - cpu.data[i]));
  EXPECT_LT(worst, 1e-4);  // metres
}

TEST_F(TrainParallelTest, TwoProcessesMatchOneProcessWithNccl_CUDA) {
  if (!torch::cuda::is_available() || torch::cuda::device_count() < 2 || !HaveNccl())
    GTEST_SKIP() << "needs 2 GPUs and a LibTorch with NCCL";
  std::string err1, err2;
  ASSERT_EQ(Train("nccl_np1", {"--device", "cuda"}, &err1), 0) << err1;
  ASSERT_EQ(Train("nccl_np2", {"--device", "cuda", "--nproc", "2", "--dist-backend", "nccl"}, &err2), 0) << err2;
  EXPECT_LE(MaxAbsDiff(Params("nccl_np1"), Params("nccl_np2")), 1e-4);
}

}  // namespace
}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
