// Sharding `tripose triangulate` by sequence (pipeline/triangulate.h).
#include <unistd.h>

#include <filesystem>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/learn/tiny_capture_testing.h"  // header only, no LibTorch
#include "tripose/pipeline/triangulate.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

TEST(AssignShards, LongestFirstToTheLeastLoadedShard) {
  // 40 -> 0, 35 -> 1, 30 -> 1 (35 < 40), 25 -> 0 (40 < 65), 20 -> 0 (65 = 65: lower index).
  EXPECT_EQ(AssignShards({40, 25, 30, 20, 35}, 2), (std::vector<int>{0, 0, 1, 0, 1}));
  EXPECT_EQ(AssignShards({10, 10, 10}, 1), (std::vector<int>{0, 0, 0}));
  EXPECT_EQ(AssignShards({5, 7}, 4), (std::vector<int>{1, 0}));  // more shards than sequences: some stay empty
  EXPECT_THROW(AssignShards({1}, 0), Error);
}

class TriangulateShardTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = (fs::temp_directory_path() / ("tripose_tri_shard_" + std::to_string(::getpid()))).string();
    fs::remove_all(root_);
    testing::TinyCaptureSpec spec;
    spec.sequences = {"a", "b", "c", "d", "e"};
    spec.frames = {40, 25, 30, 20, 35};
    paths_ = testing::WriteTinyCapture(root_, spec);
  }
  void TearDown() override { fs::remove_all(root_); }

  TriangulateOptions Options(const std::string& out, int index = 0, int count = 1) const {
    TriangulateOptions o;
    o.capture_dir = paths_.capture;
    o.cameras_path = paths_.cameras;
    o.out_dir = JoinPath(root_, out);
    o.progress = false;
    o.calib.threads = 1;
    o.triangulation.threads = 1;
    o.shard_index = index;
    o.shard_count = count;
    return o;
  }

  std::string root_;
  testing::TinyCapturePaths paths_;
};

TEST_F(TriangulateShardTest, TwoShardsWriteWhatOneProcessWrites) {
  const TriangulateResult one = RunTriangulateImpl(Options("one"));
  ASSERT_EQ(one.sequences.size(), 5u);

  // Shard 1 first: its sequences (c and e, see AssignShards above), no merged report yet.
  const TriangulateResult s1 = RunTriangulateImpl(Options("sharded", 1, 2));
  ASSERT_EQ(s1.sequences.size(), 2u);
  EXPECT_EQ(s1.sequences[0].name, "c");
  EXPECT_EQ(s1.sequences[1].name, "e");
  EXPECT_FALSE(s1.report["merged"].get<bool>());
  const std::string dir = JoinPath(root_, "sharded");
  EXPECT_FALSE(PathExists(JoinPath(dir, "triangulation.json")));
  EXPECT_FALSE(PathExists(JoinPath(dir, "a")));  // shard 0's sequence, not written by shard 1
  EXPECT_TRUE(PathExists(JoinPath(dir, ShardReportName(1, 2))));

  const TriangulateResult s0 = RunTriangulateImpl(Options("sharded", 0, 2));
  ASSERT_EQ(s0.sequences.size(), 3u);
  EXPECT_TRUE(s0.report["merged"].get<bool>());

  // Every file of every sequence is the same, byte for byte.
  for (const char* seq : {"a", "b", "c", "d", "e"})
    for (const std::string f :
         {"pose3d_world.npy", "quality.npy", "views_used.npy", "cam0.pose3d_cam.npy", "cam2.pose3d_cam.npy"}) {
      const std::string a = JoinPath(JoinPath(root_, "one"), std::string(seq) + "/" + f);
      const std::string b = JoinPath(dir, std::string(seq) + "/" + f);
      ASSERT_TRUE(PathExists(b)) << b;
      EXPECT_EQ(ReadFile(a), ReadFile(b)) << seq << "/" << f;
    }
  // The merged report is the single-process report but for the timing and the shard count.
  Json want = ReadJsonFile(JoinPath(JoinPath(root_, "one"), "triangulation.json"));
  Json got = ReadJsonFile(JoinPath(dir, "triangulation.json"));
  EXPECT_EQ(got["shards"], 2);
  for (Json* j : {&want, &got}) {
    j->erase("seconds");
    j->erase("shards");
  }
  EXPECT_EQ(got, want) << got.dump(1);
}

TEST_F(TriangulateShardTest, AStaleShardReportIsNotMerged) {
  RunTriangulateImpl(Options("stale", 0, 2));
  TriangulateOptions other = Options("stale", 1, 2);
  other.triangulation.triangulation.min_views = 3;  // another run's settings
  const TriangulateResult r = RunTriangulateImpl(other);
  EXPECT_FALSE(r.report["merged"].get<bool>());
  EXPECT_FALSE(PathExists(JoinPath(JoinPath(root_, "stale"), "triangulation.json")));
  EXPECT_FALSE(MergeTriangulationShards(JoinPath(root_, "stale"), 2));
  // Rerunning shard 0 with the same settings as shard 1 completes the run.
  TriangulateOptions again = Options("stale", 0, 2);
  again.triangulation.triangulation.min_views = 3;
  EXPECT_TRUE(RunTriangulateImpl(again).report["merged"].get<bool>());
}

TEST_F(TriangulateShardTest, ShardingNeedsACameraFileAndAnOutputDir) {
  TriangulateOptions o = Options("x", 0, 2);
  o.cameras_path.clear();
  EXPECT_THROW(o.Check(), Error);
  o = Options("x", 2, 2);
  EXPECT_THROW(o.Check(), Error);
  o = Options("", 0, 2);
  o.out_dir.clear();
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace tripose
