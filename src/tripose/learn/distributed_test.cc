#include "tripose/learn/distributed.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <string>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "tripose/core/error.h"

namespace tripose {
namespace {

int FreePort() {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  ::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
  ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(s);
  return ntohs(a.sin_port);
}

TEST(GradientBuckets, PacksParametersInOrderUpToTheBucketSize) {
  // float32: 100, 100, 1000 and 10 elements = 400, 400, 4000 and 40 bytes.
  std::vector<torch::Tensor> p = {torch::zeros({100}), torch::zeros({10, 10}), torch::zeros({1000}),
                                  torch::zeros({10})};
  GradientBuckets b(p, 1000);
  ASSERT_EQ(b.num_buckets(), 3);
  EXPECT_EQ(b.buckets()[0], (std::vector<size_t>{0, 1}));
  EXPECT_EQ(b.buckets()[1], (std::vector<size_t>{2}));  // larger than a bucket: alone
  EXPECT_EQ(b.buckets()[2], (std::vector<size_t>{3}));
  // Another dtype starts a new bucket.
  GradientBuckets m({torch::zeros({2}), torch::zeros({2}, torch::kFloat64)}, 1 << 20);
  EXPECT_EQ(m.num_buckets(), 2);
  EXPECT_THROW(GradientBuckets(p, 0), Error);
}

TEST(Communicator, OptionChecks) {
  CommunicatorOptions o;
  EXPECT_NO_THROW(o.Check());
  o.backend = "mpi";
  EXPECT_THROW(o.Check(), Error);
  o = CommunicatorOptions();
  o.timeout_s = 0;
  EXPECT_THROW(o.Check(), Error);
  o = CommunicatorOptions();
  o.bucket_mb = -1;
  EXPECT_THROW(o.Check(), Error);
}

TEST(Communicator, NcclWithoutItIsAClearError) {
  if (!HaveC10d()) GTEST_SKIP() << "no c10d in this build";
  if (HaveNccl()) GTEST_SKIP() << "this build has NCCL";
  DistributedEnv env;
  env.master_port = FreePort();
  CommunicatorOptions o;
  o.backend = "nccl";
  try {
    Communicator::Create(env, o);
    FAIL() << "nccl accepted without NCCL";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nccl needs a CUDA LibTorch built with NCCL"), std::string::npos) << e.what();
  }
}

// One process: the collectives are identities, the buckets restore every
// gradient bit for bit and turn undefined gradients into zeros.
TEST(Communicator, AloneTheCollectivesChangeNothing) {
  if (!HaveC10d()) GTEST_SKIP() << "no c10d in this build";
  DistributedEnv env;
  env.master_port = FreePort();
  auto comm = Communicator::Create(env, {});
  EXPECT_EQ(comm->size(), 1);
  EXPECT_EQ(comm->backend(), "gloo");
  torch::manual_seed(3);
  std::vector<torch::Tensor> p = {torch::randn({7, 3}).requires_grad_(), torch::randn({5}).requires_grad_(),
                                  torch::randn({2, 2}).requires_grad_()};
  (p[0].sum() * 2 + (p[1] * p[1]).sum()).backward();  // p[2] gets no gradient
  const torch::Tensor g0 = p[0].grad().clone(), g1 = p[1].grad().clone();
  GradientBuckets b(p, 64);
  b.AllreduceSum(*comm);
  EXPECT_TRUE(torch::equal(p[0].grad(), g0));
  EXPECT_TRUE(torch::equal(p[1].grad(), g1));
  ASSERT_TRUE(p[2].grad().defined());
  EXPECT_EQ(p[2].grad().abs().sum().item<float>(), 0.f);
  torch::Tensor rows = torch::arange(6, torch::kFloat32).view({3, 2});
  EXPECT_TRUE(torch::equal(comm->AllgatherRows(rows), rows));
  EXPECT_THROW(comm->RunAgreed("testing", [] { TRIPOSE_FAIL("alone and failing"); }), Error);
}

// Two real processes (this test binary run again as workers, see
// DistributedWorker below) check sums, gathers, buckets and failure agreement.
TEST(Communicator, TwoProcessesOnLoopback) {
  if (!HaveC10d()) GTEST_SKIP() << "no c10d in this build";
  char self[4096];
  const ssize_t n = ::readlink("/proc/self/exe", self, sizeof self - 1);
  ASSERT_GT(n, 0);
  self[n] = 0;
  const std::string port = std::to_string(FreePort());
  pid_t pids[2];
  for (int r = 0; r < 2; ++r) {
    pids[r] = ::fork();
    ASSERT_GE(pids[r], 0);
    if (pids[r] == 0) {
      ::setenv("TRIPOSE_DISTRIBUTED_TEST_WORKER", "1", 1);
      ::setenv("RANK", std::to_string(r).c_str(), 1);
      ::setenv("WORLD_SIZE", "2", 1);
      ::setenv("MASTER_ADDR", "127.0.0.1", 1);
      ::setenv("MASTER_PORT", port.c_str(), 1);
      ::execl(self, self, "--gtest_filter=DistributedWorker.*", static_cast<char*>(nullptr));
      ::_exit(127);
    }
  }
  for (int r = 0; r < 2; ++r) {
    int status = 0;
    ASSERT_EQ(::waitpid(pids[r], &status, 0), pids[r]);
    ASSERT_TRUE(WIFEXITED(status)) << "rank " << r << " killed by a signal";
    EXPECT_EQ(WEXITSTATUS(status), 0) << "rank " << r << " failed (its gtest output is above)";
  }
}

TEST(DistributedWorker, Collectives) {
  if (!std::getenv("TRIPOSE_DISTRIBUTED_TEST_WORKER")) GTEST_SKIP() << "run by Communicator.TwoProcessesOnLoopback";
  const DistributedEnv env = DistributedEnv::FromEnvironment();
  CommunicatorOptions o;
  o.timeout_s = 30;
  auto comm = Communicator::Create(env, o);
  const int r = comm->rank();
  ASSERT_EQ(comm->size(), 2);
  // Sums.
  std::vector<torch::Tensor> t = {torch::full({4}, float(r + 1)), torch::full({2}, double(10 * r), torch::kFloat64)};
  comm->AllreduceSum(t);
  EXPECT_TRUE(torch::equal(t[0], torch::full({4}, 3.f)));
  EXPECT_TRUE(torch::equal(t[1], torch::full({2}, 10.0, torch::kFloat64)));
  // Rows of different counts (rank 0: none, rank 1: two) in rank order.
  torch::Tensor mine = r == 0 ? torch::zeros({0, 3}) : torch::full({2, 3}, 7.f);
  torch::Tensor all = comm->AllgatherRows(mine);
  EXPECT_TRUE(torch::equal(all, torch::full({2, 3}, 7.f)));
  mine = torch::full({r + 1, 3}, float(r));
  all = comm->AllgatherRows(mine);
  ASSERT_EQ(all.size(0), 3);
  EXPECT_EQ(all[0][0].item<float>(), 0.f);
  EXPECT_EQ(all[2][2].item<float>(), 1.f);
  // Buckets: the gradients summed; rank 0 leaves one undefined (counts as 0).
  std::vector<torch::Tensor> p = {torch::zeros({3}).requires_grad_(), torch::zeros({300}).requires_grad_()};
  p[0].mutable_grad() = torch::full({3}, float(r + 1));
  if (r == 1) p[1].mutable_grad() = torch::full({300}, 0.5f);
  GradientBuckets b(p, 16);
  ASSERT_EQ(b.num_buckets(), 2);
  b.AllreduceSum(*comm);
  EXPECT_TRUE(torch::equal(p[0].grad(), torch::full({3}, 3.f)));
  EXPECT_TRUE(torch::equal(p[1].grad(), torch::full({300}, 0.5f)));
  // Broadcast from rank 0.
  std::vector<torch::Tensor> w = {torch::full({5}, float(r == 0 ? 42 : -1))};
  comm->Broadcast(w, 0);
  EXPECT_EQ(w[0][4].item<float>(), 42.f);
  // A failure on rank 1 reaches rank 0 with rank 1's message.
  try {
    comm->RunAgreed("testing", [&] {
      if (r == 1) TRIPOSE_FAIL("boom on rank one");
    });
    FAIL() << "rank " << r << ": the failure was not agreed";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), r == 1 ? "boom on rank one" : "rank 1 failed while testing: boom on rank one");
  }
  // And the group still works afterwards.
  comm->RunAgreed("continuing", [] {});
  comm->Barrier();
}

}  // namespace
}  // namespace tripose
