// A real `tripose train` process killed with SIGKILL again and again (with a
// checkpoint after every step, so that many kills land inside a checkpoint
// write), each time restarted with --resume: the run must end with exactly
// the losses and weights of a run never interrupted, and no restart may read
// a half-written checkpoint.
#ifdef TRIPOSE_HAVE_TORCH

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include <torch/torch.h>

#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/learn/tiny_capture_testing.h"
#include "tripose/learn/trainer.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::vector<std::string> TrainArgs(const std::string& exe, const testing::TinyCapturePaths& p, const std::string& out,
                                   bool resume) {
  std::vector<std::string> a = {exe,
                                "train",
                                "--capture",
                                p.capture,
                                "--triangulation",
                                p.triangulation,
                                "--train-seqs",
                                "s0,s1",
                                "--mode",
                                "mv",
                                "--window",
                                "9",
                                "--hidden",
                                "32",
                                "--blocks",
                                "1",
                                "--epochs",
                                "6",
                                "--batch",
                                "8",
                                "--threads",
                                "1",
                                "--seed",
                                "7",
                                "--checkpoint-every",
                                "1",
                                "--log-every",
                                "1",
                                "--progress",
                                "silent",
                                "--out",
                                out};
  if (resume) a.push_back("--resume");
  return a;
}

pid_t Spawn(const std::vector<std::string>& args) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<std::string> copy = args;
    std::vector<char*> argv;
    for (auto& s : copy) argv.push_back(s.data());
    argv.push_back(nullptr);
    // Silence the child's stderr (the resume notes) to keep the test log short.
    if (std::FILE* f = std::freopen("/dev/null", "w", stderr)) (void)f;
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

// Step losses of metrics.jsonl, in file order, and whether the steps are
// 1, 2, 3, ... without gaps or repeats.
std::vector<double> StepLosses(const std::string& dir, bool* contiguous) {
  std::vector<double> losses;
  std::ifstream in(JoinPath(dir, "metrics.jsonl"));
  std::string line;
  int64_t expect = 1;
  *contiguous = true;
  while (std::getline(in, line)) {
    const Json j = Json::parse(line);
    if (j.value("kind", "") != "step") continue;
    if (j["step"].get<int64_t>() != expect) *contiguous = false;
    ++expect;
    losses.push_back(j["loss"].get<double>());
  }
  return losses;
}

TEST(TrainKill, RepeatedSigkillThenResumeEqualsAnUninterruptedRun) {
  const std::string exe = JoinPath(TRIPOSE_BINARY_DIR, "tripose");
  if (!PathExists(exe)) GTEST_SKIP() << "the tripose binary is not built: " << exe;
  const std::string root = "/tmp/tripose_train_kill_test_" + std::to_string(::getpid());
  fs::remove_all(root);
  const testing::TinyCapturePaths paths = testing::WriteTinyCapture(JoinPath(root, "data"));

  // The reference: one uninterrupted process.
  const std::string ref = JoinPath(root, "ref");
  const auto t0 = Clock::now();
  {
    const pid_t pid = Spawn(TrainArgs(exe, paths, ref, false));
    ASSERT_GT(pid, 0);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "reference run failed, status " << status;
  }
  const double ref_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  bool ref_contiguous = false;
  const std::vector<double> ref_losses = StepLosses(ref, &ref_contiguous);
  ASSERT_TRUE(ref_contiguous);
  ASSERT_GT(ref_losses.size(), 20u);

  // The victim: killed after a varying number of new checkpoints (watched
  // through last.pt's modification time), plus a varying delay of 0-19 ms
  // so that kills land inside steps and inside checkpoint writes; restarted
  // with --resume (from scratch when no checkpoint exists yet).
  const std::string out = JoinPath(root, "killed");
  const std::string last = JoinPath(out, "last.pt");
  int kills_mid_run = 0, resumes = 0;
  for (int round = 0; round < 8; ++round) {
    const bool resume = PathExists(last) || PathExists(JoinPath(out, "last.prev.pt"));
    if (!resume) fs::remove_all(out);
    resumes += resume;
    const pid_t pid = Spawn(TrainArgs(exe, paths, out, resume));
    ASSERT_GT(pid, 0);
    const int wanted = 2 + (round * 5) % 7;  // new checkpoints before the kill
    int seen = 0;
    fs::file_time_type stamp{};
    bool have_stamp = false;
    std::error_code ec;
    if (PathExists(last)) {
      stamp = fs::last_write_time(last, ec);
      have_stamp = !ec;
    }
    int status = 0;
    bool exited = false;
    const auto start = Clock::now();
    while (seen < wanted && Clock::now() - start < std::chrono::seconds(60)) {
      if (::waitpid(pid, &status, WNOHANG) == pid) {
        exited = true;
        break;
      }
      const auto t = fs::last_write_time(last, ec);
      if (!ec && (!have_stamp || t != stamp)) {
        stamp = t;
        have_stamp = true;
        ++seen;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    if (exited) {
      ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "a resumed run failed, status " << status;
      break;  // it finished before the kill
    }
    std::this_thread::sleep_for(std::chrono::milliseconds((round * 7) % 20));
    ::kill(pid, SIGKILL);
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    if (WIFSIGNALED(status)) ++kills_mid_run;
  }
  // Finish it.
  {
    const bool resume = PathExists(JoinPath(out, "last.pt")) || PathExists(JoinPath(out, "last.prev.pt"));
    if (!resume) fs::remove_all(out);
    const pid_t pid = Spawn(TrainArgs(exe, paths, out, resume));
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "the final resume failed, status " << status;
  }
  std::printf("[ %d SIGKILLs mid-run, %d resumes; reference run %.2f s, %zu steps ]\n", kills_mid_run, resumes,
              ref_seconds, ref_losses.size());
  EXPECT_GE(kills_mid_run, 6);
  EXPECT_GE(resumes, 5);

  // The same losses, step by step, as the uninterrupted run.
  bool contiguous = false;
  const std::vector<double> losses = StepLosses(out, &contiguous);
  EXPECT_TRUE(contiguous) << "metrics.jsonl has gaps or repeated steps";
  ASSERT_EQ(losses.size(), ref_losses.size());
  for (size_t i = 0; i < losses.size(); ++i) EXPECT_EQ(losses[i], ref_losses[i]) << "step " << i + 1;

  // The same weights.
  const LoadedLifter a = LoadLifter(ref, "last"), b = LoadLifter(out, "last");
  EXPECT_EQ(a.checkpoint.global_step, b.checkpoint.global_step);
  const auto pa = a.model->parameters(), pb = b.model->parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(torch::equal(pa[i], pb[i])) << "parameter " << i;

  // Every checkpoint under a final name is complete.
  for (const char* name : {"last.pt", "last.prev.pt"}) {
    const std::string p = JoinPath(out, name);
    if (PathExists(p)) {
      EXPECT_NO_THROW(ReadCheckpointInfo(p)) << p;
    }
  }
  fs::remove_all(root);
}

}  // namespace
}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
