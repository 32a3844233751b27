#include "tripose/learn/threading.h"

#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include "tripose/core/error.h"

namespace tripose {
namespace {

TEST(Threading, SetsBothPoolsAndRestoresBlas) {
  SetComputeThreads(2);
  EXPECT_EQ(at::get_num_threads(), 2);
  const int blas = BlasThreads();
  if (blas < 0) GTEST_SKIP() << "the BLAS in this process is not OpenBLAS: " << BlasDescription();
  EXPECT_EQ(blas, 2);
  EXPECT_NE(BlasDescription().find("OpenBLAS"), std::string::npos) << BlasDescription();
  {
    ScopedBlasThreads one(1);
    EXPECT_EQ(BlasThreads(), 1);
    {
      ScopedBlasThreads three(3);
      EXPECT_EQ(BlasThreads(), 3);
    }
    EXPECT_EQ(BlasThreads(), 1);
  }
  EXPECT_EQ(BlasThreads(), 2);
  SetComputeThreads(1);
  EXPECT_EQ(at::get_num_threads(), 1);
  EXPECT_EQ(BlasThreads(), 1);
  EXPECT_THROW(SetComputeThreads(0), Error);
}

// The fused GRU splits each step by hidden units over at::parallel_for; in a
// library compiled without OpenMP that loop runs on one thread.
TEST(Threading, ParallelForInThisLibrarySpreadsOverTheThreads) {
  SetComputeThreads(2);
  EXPECT_EQ(ParallelForThreads(), 2);
  SetComputeThreads(1);
  EXPECT_EQ(ParallelForThreads(), 1);
}

}  // namespace
}  // namespace tripose
