#include "tripose/pipeline/session.h"

#include <filesystem>
#include <thread>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/error_testing.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/core/temp_dir_testing.h"
#include "tripose/io/c3d.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

TEST(Session, FindsTrialsByTheirPoseFolderAndRefusesAmbiguity) {
  const std::string d = testing::NewTempDir("session_find");
  MakeDirs(d + "/P1/T02/pose/cam02_json");
  MakeDirs(d + "/P1/T02/pose/cam01_json");
  MakeDirs(d + "/P1/T01/pose/cam01_json");
  MakeDirs(d + "/P1/T01/pose-associated/cam01_json");
  MakeDirs(d + "/P1/T03/pose/notes");  // no <camera>_json: not a trial
  std::vector<SessionTrial> t = FindSessionTrials(d, "pose");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].name, "T01");
  EXPECT_EQ(t[1].name, "T02");
  ASSERT_EQ(t[1].camera_folders.size(), 2u);
  EXPECT_EQ(fs::path(t[1].camera_folders[0]).filename(), "cam01_json");
  EXPECT_EQ(FindSessionTrials(d, "pose-associated").size(), 1u);
  EXPECT_NE(testing::ErrorOf([&] { (void)FindSessionTrials(d, "videos"); }).find("no trial under"), std::string::npos);
  MakeDirs(d + "/P2/T01/pose/cam01_json");
  EXPECT_NE(testing::ErrorOf([&] { (void)FindSessionTrials(d, "pose"); }).find("two trials are named 'T01'"),
            std::string::npos);
}

// The real Pose2Sim demo session: two trials, one calibration pooled, a TRC
// and C3D per trial and person, then a second run that redoes nothing.
TEST(Session, Pose2SimDemoFromDetectionsToATrcPerTrialThenResumes) {
  const std::string root = std::string(TRIPOSE_SHARED_DIR) + "/data/pose2sim/S00_Demo_Session";
  if (!PathExists(root)) GTEST_SKIP() << "shared data absent: " << root;
  SessionOptions o;
  o.dir = root;
  o.out = testing::NewTempDir("session_p2s");
  o.progress = false;
  o.filter.cutoff_hz = 6;
  o.filter.fill_gaps = 10;
  const SessionResult r = RunSessionImpl(o);
  ASSERT_EQ(r.trials.size(), 2u);
  EXPECT_EQ(r.summary["calibration"]["trials_pooled"], 2);
  const double median = r.summary["calibration"]["rotation_vs_toml_deg"]["median"].get<double>();
  EXPECT_LT(median, 2.0);
  for (const SessionTrial& t : r.trials) {
    const std::string trc = JoinPath(JoinPath(o.out, t.name), t.name + ".trc");
    ASSERT_TRUE(PathExists(trc)) << trc;
    EXPECT_EQ(ReadFile(trc).substr(0, 12), "PathFileType");
    const C3dPoints c = ReadC3d(ReadFile(JoinPath(JoinPath(o.out, t.name), t.name + ".c3d")), "c3d");
    EXPECT_GT(c.frames, 0);
  }
  EXPECT_TRUE(PathExists(JoinPath(o.out, "Calib_tripose.toml")));
  EXPECT_TRUE(r.steps_skipped.empty());
  // The posture-levelled vertical is not measured: said in the output and the JSON.
  ASSERT_EQ(r.summary["warnings"].size(), 1u);
  EXPECT_NE(r.summary["warnings"][0].get<std::string>().find("levelled from each person's posture"), std::string::npos);
  EXPECT_NE(r.table.find("warning: the TRC/C3D vertical"), std::string::npos);
  EXPECT_NE(ReadFile(JoinPath(o.out, "session.json")).find("levelled from each person's posture"), std::string::npos);
  // Again: every step is up to date.
  const SessionResult again = RunSessionImpl(o);
  EXPECT_TRUE(again.steps_run.empty()) << again.steps_run.size() << " steps ran again";
  // A newer calibration redoes the triangulation and the exports, not the import.
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  fs::last_write_time(JoinPath(o.out, "cameras.json"), fs::file_time_type::clock::now());
  const SessionResult third = RunSessionImpl(o);
  EXPECT_EQ(std::count(third.steps_run.begin(), third.steps_run.end(), "triangulate"), 1);
  EXPECT_EQ(std::count(third.steps_run.begin(), third.steps_run.end(), "calibrate"), 0);
  for (const std::string& s : third.steps_run) EXPECT_NE(s.rfind("import", 0), 0u) << s;
  fs::remove_all(o.out);
}

}  // namespace
}  // namespace tripose
