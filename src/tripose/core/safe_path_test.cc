#include "tripose/core/safe_path.h"

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <functional>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/error_testing.h"
#include "tripose/core/fs.h"
#include "tripose/core/temp_dir_testing.h"

namespace tripose {
namespace {

using testing::ErrorOf;

TEST(SafeName, AcceptsPlainNamesAndRefusesEverythingElse) {
  for (const char* ok : {"cam0", "int_cam01_img", "S1.walk-2", "a", "..a", "a..b"}) EXPECT_TRUE(IsSafeName(ok)) << ok;
  EXPECT_TRUE(IsSafeName(std::string(kMaxNameLength, 'x')));
  EXPECT_EQ(UnsafeNameReason(""), "empty");
  EXPECT_EQ(UnsafeNameReason(".."), "'.' and '..' are not names");
  EXPECT_EQ(UnsafeNameReason("."), "'.' and '..' are not names");
  EXPECT_EQ(UnsafeNameReason("a/b"), "contains '/'");
  EXPECT_EQ(UnsafeNameReason("/abs"), "contains '/'");
  EXPECT_EQ(UnsafeNameReason("a\\b"), "contains '\\'");
  EXPECT_EQ(UnsafeNameReason("a b"), "contains ' '");
  EXPECT_EQ(UnsafeNameReason(std::string("a\nb")), "contains a control character");
  EXPECT_EQ(UnsafeNameReason("caméra"), "contains a non-ASCII character");
  EXPECT_EQ(UnsafeNameReason(std::string(kMaxNameLength + 1, 'x')), "longer than 128 characters");
  const std::string e = ErrorOf([] { CheckSafeName("../../../x", "capture.json cameras[2]", "camera name"); });
  EXPECT_EQ(e,
            "capture.json cameras[2]: camera name '../../../x' is not a safe name (contains '/'); names may use "
            "letters, digits, '.', '_' and '-' (at most 128 characters)");
}

TEST(SafeName, OutputPathRefusesEveryUnsafeComponent) {
  EXPECT_EQ(OutputPath("out", {"walk", "cam0.pose3d_cam.npy"}), "out/walk/cam0.pose3d_cam.npy");
  for (const char* bad : {"../x", "/etc/passwd", "", "a/b", ".."}) {
    const std::string e = ErrorOf([&] { OutputPath("out", {"walk", bad}); });
    EXPECT_NE(e.find("output path under out: component"), std::string::npos) << bad << ": " << e;
  }
  EXPECT_NE(ErrorOf([] { OutputPath("", {"a"}); }).find("empty"), std::string::npos);
}

TEST(InputPaths, RelativeAndInsideTheFolder) {
  EXPECT_EQ(ErrorOf([] { CheckRelativeInputPath("s/a.npy", "f"); }), "");
  EXPECT_EQ(ErrorOf([] { CheckRelativeInputPath("./s/../s/a.npy", "f"); }), "");
  EXPECT_NE(ErrorOf([] { CheckRelativeInputPath("/s/a.npy", "f"); }).find("absolute"), std::string::npos);
  EXPECT_NE(ErrorOf([] { CheckRelativeInputPath("../a.npy", "f"); }).find("leaves the folder"), std::string::npos);
  EXPECT_NE(ErrorOf([] { CheckRelativeInputPath("s/../../a.npy", "f"); }).find("leaves the folder"), std::string::npos);
  EXPECT_NE(ErrorOf([] { CheckRelativeInputPath("", "f"); }).find("empty"), std::string::npos);
  EXPECT_NE(ErrorOf([] { CheckRelativeInputPath("s/..", "f"); }).find("the folder itself"), std::string::npos);
}

TEST(InputPaths, ResolveFollowsSymlinksAndNeedsARegularFile) {
  namespace fs = std::filesystem;
  const std::string root = testing::NewTempDir("safe_path_root");
  const std::string other = testing::NewTempDir("safe_path_other");
  WriteFileAtomic(JoinPath(root, "in.npy"), "x");
  WriteFileAtomic(JoinPath(other, "out.npy"), "x");
  fs::create_symlink(JoinPath(other, "out.npy"), JoinPath(root, "link_out.npy"));
  fs::create_symlink("in.npy", JoinPath(root, "link_in.npy"));
  fs::create_symlink(other, JoinPath(root, "dirlink"));
  ASSERT_EQ(::mkfifo(JoinPath(root, "fifo").c_str(), 0600), 0);
  EXPECT_NE(ResolveInputInside(root, "in.npy", "f").find("in.npy"), std::string::npos);
  EXPECT_NE(ResolveInputInside(root, "link_in.npy", "f").find("in.npy"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ResolveInputInside(root, "link_out.npy", "f"); }).find("outside"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ResolveInputInside(root, "dirlink/out.npy", "f"); }).find("outside"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ResolveInputInside(root, "fifo", "f"); }).find("not a regular file"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ResolveInputInside(root, "missing.npy", "f"); }).find("cannot open"), std::string::npos);
}

// Every reader goes through ReadFile: a FIFO (which blocked open() forever)
// and a device (/dev/zero: read until memory ran out) are refused at once.
TEST(ReadFile, RefusesFifosDevicesAndDirectoriesAndBoundsTheSize) {
  const std::string dir = testing::NewTempDir("readfile");
  const std::string fifo = JoinPath(dir, "pipe.json");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(ErrorOf([&] { ReadFile(fifo); }).find("not a regular file (a FIFO)"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ReadFile("/dev/zero"); }).find("not a regular file (a character device)"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadFile(dir); }).find("not a regular file (a directory)"), std::string::npos);
  WriteFileAtomic(JoinPath(dir, "ten"), "0123456789");
  EXPECT_EQ(ReadFile(JoinPath(dir, "ten")), "0123456789");
  EXPECT_NE(ErrorOf([&] { ReadFile(JoinPath(dir, "ten"), 9); }).find("is 10 bytes, larger than the 9"),
            std::string::npos);
  int64_t size = 0;
  EXPECT_EQ(ReadFilePrefix(JoinPath(dir, "ten"), 4, &size), "0123");
  EXPECT_EQ(size, 10);
}

TEST(BaseName, LastComponentIgnoringTrailingSlashes) {
  EXPECT_EQ(BaseName("a/b/walk.trc"), "walk.trc");
  EXPECT_EQ(BaseName("walk.trc"), "walk.trc");
  EXPECT_EQ(BaseName("pose/cam01_json/"), "cam01_json");
  EXPECT_EQ(BaseName("pose/cam01_json//"), "cam01_json");
  EXPECT_EQ(BaseName("/"), "");
  EXPECT_EQ(BaseName(""), "");
}

TEST(AtomicTempName, MatchesOnlyWriteFileAtomicLeftovers) {
  EXPECT_TRUE(IsAtomicTempName("last.pt.tmp.12345"));
  EXPECT_TRUE(IsAtomicTempName("a.tmp.1"));
  EXPECT_FALSE(IsAtomicTempName("last.pt"));
  EXPECT_FALSE(IsAtomicTempName("a.tmp."));
  EXPECT_FALSE(IsAtomicTempName("a.tmp.12x"));
  EXPECT_FALSE(IsAtomicTempName(".tmp.12"));
  EXPECT_EQ(AtomicTempName("x/y.json"), "x/y.json.tmp." + std::to_string(::getpid()));
}

}  // namespace
}  // namespace tripose
