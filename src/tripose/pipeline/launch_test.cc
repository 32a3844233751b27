#include "tripose/pipeline/launch.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "tripose/core/fs.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("tripose_launch_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

TEST(Launch, EveryWorkerSeesItsRankAndTheSharedStore) {
  const std::string dir = TempDir("env");
  LaunchOptions o;
  o.nproc = 3;
  o.name = "test";
  const LaunchResult r = LaunchWorkers(
      {"/bin/sh", "-c",
       "echo \"$RANK $WORLD_SIZE $LOCAL_RANK $MASTER_ADDR $MASTER_PORT $TRIPOSE_LAUNCHED\" > " + dir + "/$RANK.txt"},
      o);
  EXPECT_EQ(r.exit_code, 0) << r.failure;
  EXPECT_EQ(r.failed_rank, -1);
  ASSERT_EQ(r.statuses.size(), 3u);
  EXPECT_GT(r.master_port, 0);
  for (int k = 0; k < 3; ++k) {
    const std::string got = ReadFile(dir + "/" + std::to_string(k) + ".txt");
    std::ostringstream want;
    want << k << " 3 " << k << " 127.0.0.1 " << r.master_port << " 1\n";
    EXPECT_EQ(got, want.str());
  }
  fs::remove_all(dir);
}

TEST(Launch, AFailingWorkerFailsTheRunWithItsMessageAndStopsTheOthers) {
  LaunchOptions o;
  o.nproc = 3;
  o.grace_s = 2;
  o.name = "train --nproc 3";
  const auto t0 = std::chrono::steady_clock::now();
  const LaunchResult r =
      LaunchWorkers({"/bin/sh", "-c",
                     "if [ \"$RANK\" = 2 ]; then echo 'tripose train: error: rank two broke' >&2; exit 3; fi; "
                     "exec sleep 30"},
                    o);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.failed_rank, 2);
  EXPECT_EQ(r.failure, "train --nproc 3: rank 2 failed (exit status 3): tripose train: error: rank two broke");
  ASSERT_EQ(r.statuses.size(), 3u);
  EXPECT_EQ(r.statuses[2], 3);
  EXPECT_EQ(r.statuses[0], 128 + SIGTERM);  // stopped by the launcher, not left sleeping
  EXPECT_EQ(r.statuses[1], 128 + SIGTERM);
  EXPECT_LT(s, 10.0);
}

TEST(Launch, SurvivorsIgnoringSigtermAreKilledAfterTheGrace) {
  LaunchOptions o;
  o.nproc = 2;
  o.grace_s = 0.5;
  // Rank 1 fails only once rank 0 has set its trap (a marker file), so that
  // the SIGTERM never reaches a shell that has not ignored it yet.
  const std::string marker = "/tmp/tripose_launch_test_trap_" + std::to_string(::getpid());
  std::remove(marker.c_str());
  const LaunchResult r = LaunchWorkers({"/bin/sh", "-c",
                                        "if [ \"$RANK\" = 1 ]; then while [ ! -e " + marker +
                                            " ]; do sleep 0.01; done; exit 1; fi; "
                                            "trap '' TERM; touch " +
                                            marker + "; sleep 20 & wait; sleep 20"},
                                       o);
  std::remove(marker.c_str());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.failed_rank, 1);
  EXPECT_EQ(r.statuses[0], 128 + SIGKILL);
}

TEST(Launch, AMissingProgramIsAFailure) {
  LaunchOptions o;
  o.nproc = 2;
  const LaunchResult r = LaunchWorkers({"/nonexistent/tripose"}, o);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.failure.find("exit status 127"), std::string::npos) << r.failure;
}

TEST(Launch, FreePortAndSelfExecutable) {
  const int p = FreeTcpPort();
  EXPECT_GT(p, 0);
  EXPECT_LE(p, 65535);
  EXPECT_TRUE(PathExists(SelfExecutable()));
}

}  // namespace
}  // namespace tripose
