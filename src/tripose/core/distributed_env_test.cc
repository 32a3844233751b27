#include "tripose/core/distributed_env.h"

#include <cstdlib>

#include <gtest/gtest.h>

#include "tripose/core/error.h"

namespace tripose {
namespace {

class DistributedEnvTest : public ::testing::Test {
 protected:
  void SetUp() override { Clear(); }
  void TearDown() override { Clear(); }
  static void Clear() {
    for (const char* v : {"RANK", "WORLD_SIZE", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"}) ::unsetenv(v);
  }
};

TEST_F(DistributedEnvTest, AloneWithoutVariables) {
  const DistributedEnv e = DistributedEnv::FromEnvironment();
  EXPECT_EQ(e.rank, 0);
  EXPECT_EQ(e.world_size, 1);
  EXPECT_FALSE(e.parallel());
  EXPECT_FALSE(e.from_environment);
}

TEST_F(DistributedEnvTest, ReadsTheTorchrunVariables) {
  ::setenv("RANK", "3", 1);
  ::setenv("WORLD_SIZE", "4", 1);
  ::setenv("LOCAL_RANK", "1", 1);
  ::setenv("MASTER_ADDR", "node7", 1);
  ::setenv("MASTER_PORT", "29511", 1);
  const DistributedEnv e = DistributedEnv::FromEnvironment();
  EXPECT_EQ(e.rank, 3);
  EXPECT_EQ(e.world_size, 4);
  EXPECT_EQ(e.local_rank, 1);
  EXPECT_EQ(e.master_addr, "node7");
  EXPECT_EQ(e.master_port, 29511);
  EXPECT_TRUE(e.parallel());
  EXPECT_EQ(e.BriefReport(), "rank 3/4 (local 1), store node7:29511");
}

TEST_F(DistributedEnvTest, LocalRankDefaultsToRank) {
  ::setenv("RANK", "1", 1);
  ::setenv("WORLD_SIZE", "2", 1);
  EXPECT_EQ(DistributedEnv::FromEnvironment().local_rank, 1);
}

TEST_F(DistributedEnvTest, RejectsBadValuesNamingTheVariable) {
  ::setenv("RANK", "2", 1);
  ::setenv("WORLD_SIZE", "2", 1);
  try {
    DistributedEnv::FromEnvironment();
    FAIL() << "RANK=2 of 2 accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("RANK='2'"), std::string::npos) << e.what();
  }
  ::setenv("RANK", "x", 1);
  EXPECT_THROW(DistributedEnv::FromEnvironment(), Error);
  ::setenv("RANK", "0", 1);
  ::setenv("MASTER_PORT", "70000", 1);
  EXPECT_THROW(DistributedEnv::FromEnvironment(), Error);
  ::unsetenv("MASTER_PORT");
  ::unsetenv("WORLD_SIZE");
  EXPECT_THROW(DistributedEnv::FromEnvironment(), Error);  // RANK without WORLD_SIZE
}

TEST(ParseShard, AcceptsIOverN) {
  int i = -1, n = -1;
  ParseShard("2/5", &i, &n, "--shard");
  EXPECT_EQ(i, 2);
  EXPECT_EQ(n, 5);
  for (const char* bad : {"5/5", "-1/2", "1/0", "1", "a/b", "1/2/3", ""})
    EXPECT_THROW(ParseShard(bad, &i, &n, "--shard"), Error) << bad;
}

}  // namespace
}  // namespace tripose
