#include "tripose/core/output_folder.h"

#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <functional>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/error_testing.h"
#include "tripose/core/fs.h"
#include "tripose/core/temp_dir_testing.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

using testing::ErrorOf;

// The names directly inside `dir`, sorted.
std::vector<std::string> Entries(const std::string& dir) {
  std::vector<std::string> v;
  for (const auto& e : fs::directory_iterator(dir)) v.push_back(e.path().filename().string());
  std::sort(v.begin(), v.end());
  return v;
}

void WriteOld(const std::string& final_dir) {
  WriteFileAtomic(JoinPath(final_dir, "result.json"), "old");
  WriteFileAtomic(JoinPath(final_dir, "seq_old/a.npy"), "old a");
}

TEST(StagedFolder, CommitReplacesTheWholeFolder) {
  const std::string root = testing::NewTempDir("staged_commit");
  const std::string out = JoinPath(root, "tri");
  WriteOld(out);
  {
    StagedFolder s(out, "test", "result.json");
    EXPECT_EQ(fs::path(s.path()).parent_path(), fs::path(root));
    WriteFileAtomic(JoinPath(s.path(), "seq_new/a.npy"), "new a");
    // Until the commit, readers see the old complete result.
    EXPECT_EQ(ReadFile(JoinPath(out, "result.json")), "old");
    WriteFileAtomic(JoinPath(s.path(), "result.json"), "new");
    s.Commit();
  }
  EXPECT_EQ(Entries(out), (std::vector<std::string>{"result.json", "seq_new"}));  // nothing of the old run
  EXPECT_EQ(ReadFile(JoinPath(out, "result.json")), "new");
  EXPECT_EQ(Entries(root), (std::vector<std::string>{"tri"}));  // no staging folder, no lock file left
  // A first run into a folder that does not exist yet.
  {
    StagedFolder s(JoinPath(root, "fresh"), "test", "result.json");
    WriteFileAtomic(JoinPath(s.path(), "result.json"), "1");
    s.Commit();
  }
  EXPECT_EQ(ReadFile(JoinPath(root, "fresh/result.json")), "1");
}

TEST(StagedFolder, AFailedRunLeavesTheOldResult) {
  const std::string root = testing::NewTempDir("staged_fail");
  const std::string out = JoinPath(root, "tri");
  WriteOld(out);
  try {
    StagedFolder s(out, "test", "result.json");
    WriteFileAtomic(JoinPath(s.path(), "seq_new/a.npy"), "new a");
    throw Error("failed half-way");
  } catch (const Error&) {
  }
  EXPECT_EQ(Entries(out), (std::vector<std::string>{"result.json", "seq_old"}));
  EXPECT_EQ(Entries(root), (std::vector<std::string>{"tri"}));
}

TEST(StagedFolder, AKilledRunLeavesTheOldResultAndTheNextRunCleansUp) {
  const std::string root = testing::NewTempDir("staged_kill");
  const std::string out = JoinPath(root, "tri");
  WriteOld(out);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    StagedFolder s(out, "test", "result.json");
    WriteFileAtomic(JoinPath(s.path(), "seq_new/a.npy"), "new a");
    ::raise(SIGKILL);  // killed half-way, before the commit
    ::_exit(0);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(ReadFile(JoinPath(out, "result.json")), "old");
  EXPECT_EQ(Entries(out), (std::vector<std::string>{"result.json", "seq_old"}));
  EXPECT_EQ(Entries(root).size(), 3u);  // tri, the killed run's staging folder and its lock file
  WriteFileAtomic(JoinPath(out, "seq_old/b.npy.tmp.999999"), "a temp file of an older in-place writer");
  StagedFolder next(out, "test", "result.json");
  EXPECT_EQ(next.stale_removed(), 2);  // the staging folder and the temp file
  EXPECT_FALSE(PathExists(JoinPath(out, "seq_old/b.npy.tmp.999999")));
  next.Commit();
}

TEST(StagedFolder, RefusesAFolderThatIsNotThisCommandsOutput) {
  const std::string root = testing::NewTempDir("staged_refuse");
  WriteFileAtomic(JoinPath(root, "photos/holiday.jpg"), "precious");
  const std::string e = ErrorOf([&] { StagedFolder s(JoinPath(root, "photos"), "triangulate", "triangulation.json"); });
  EXPECT_NE(e.find("exists and is not a triangulate output (no triangulation.json)"), std::string::npos) << e;
  EXPECT_EQ(ReadFile(JoinPath(root, "photos/holiday.jpg")), "precious");
  WriteFileAtomic(JoinPath(root, "file"), "x");
  EXPECT_NE(ErrorOf([&] { StagedFolder s(JoinPath(root, "file"), "t", "m"); }).find("exists and is not a folder"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { StagedFolder s("", "t", "m"); }).find("empty"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { StagedFolder s("/", "t", "m"); }).find("cannot be an output folder"), std::string::npos);
  fs::create_directories(JoinPath(root, "empty"));
  StagedFolder ok(JoinPath(root, "empty"), "t", "m");  // an empty folder is fine
}

TEST(StagedFolder, PutsBackAnOldResultMovedAsideByAKilledFallbackCommit) {
  const std::string root = testing::NewTempDir("staged_old");
  WriteOld(JoinPath(root, ".tri.old.999999"));
  StagedFolder s(JoinPath(root, "tri"), "test", "result.json");
  EXPECT_EQ(ReadFile(JoinPath(root, "tri/result.json")), "old");
}

TEST(FolderLock, ASecondWriterGetsAnErrorAtOnce) {
  const std::string root = testing::NewTempDir("lock");
  const std::string out = JoinPath(root, "model");
  {
    FolderLock held(out, "train");
    const std::string e = ErrorOf([&] { FolderLock again(out, "train"); });
    EXPECT_NE(
        e.find("model: another process is writing this folder (tripose train, pid " + std::to_string(::getpid()) + ")"),
        std::string::npos)
        << e;
    EXPECT_NE(ErrorOf([&] { StagedFolder s(out, "triangulate", "x"); }).find("another process"), std::string::npos);
    // Another process is refused as well.
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      try {
        FolderLock l(out, "train");
      } catch (const Error&) {
        ::_exit(3);
      }
      ::_exit(0);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 3);
  }
  FolderLock after(out, "train");  // released with its holder
  // Shards share a lock; an exclusive writer is kept out while they run.
  const std::string tri = JoinPath(root, "tri");
  FolderLock a(tri, "triangulate --shard", FolderLock::Mode::kShared);
  FolderLock b(tri, "triangulate --shard", FolderLock::Mode::kShared);
  EXPECT_NE(ErrorOf([&] { FolderLock x(tri, "triangulate"); }).find("another process"), std::string::npos);
}

TEST(StaleTempFiles, RemovedInFoldersAndBesideFilesWhenTheirWriterIsGone) {
  const std::string root = testing::NewTempDir("stale");
  WriteFileAtomic(JoinPath(root, "m/last.pt.tmp.999999901"), "x");
  WriteFileAtomic(JoinPath(root, "m/sub/options.json.tmp.12"), "x");
  WriteFileAtomic(JoinPath(root, "m/last.pt"), "keep");
  EXPECT_EQ(RemoveStaleTempFiles(JoinPath(root, "m")), 2);
  EXPECT_TRUE(PathExists(JoinPath(root, "m/last.pt")));
  // Beside a file: dead writers' temp files go, a live writer's stay.
  const std::string video = JoinPath(root, "v/render.mp4");
  WriteFileAtomic(JoinPath(root, "v/render.tmp.999999902.mp4"), "dead");  // no such pid (beyond pid_max)
  WriteFileAtomic(JoinPath(root, "v/render.mp4.tmp.999999903"), "dead");
  WriteFileAtomic(JoinPath(root, "v/render.tmp." + std::to_string(::getppid()) + ".mp4"), "alive");
  WriteFileAtomic(JoinPath(root, "v/other.mp4.tmp.999999904"), "not ours");
  EXPECT_EQ(RemoveStaleTempSiblings(video), 2);
  EXPECT_TRUE(PathExists(JoinPath(root, "v/render.tmp." + std::to_string(::getppid()) + ".mp4")));
  EXPECT_TRUE(PathExists(JoinPath(root, "v/other.mp4.tmp.999999904")));
}

}  // namespace
}  // namespace tripose
