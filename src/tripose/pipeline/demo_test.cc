// `tripose demo --quick` end to end (RunDemoImpl), with a training budget
// that is spent after the first step, so that the time-budget stop is
// exercised too (the budget is checked after every step).
#include "tripose/pipeline/demo.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose {
namespace {

TEST(Demo, QuickRunPrintsAndWritesEveryStep) {
  DemoOptions o;
  o.quick = true;
  o.threads = 2;
  o.train_minutes = 1e-6;  // spent by the first step: training stops after it
  o.out_dir = "/tmp/tripose_demo_test_" + std::to_string(::getpid());
  std::filesystem::remove_all(o.out_dir);
  const Json s = RunDemoImpl(o);
  EXPECT_TRUE(PathExists(JoinPath(o.out_dir, "demo_summary.json")));
  EXPECT_TRUE(PathExists(JoinPath(o.out_dir, "cameras.json")));
  EXPECT_LT(s["calibrate"]["rotation_error_median_deg"].get<double>(), 0.5);
  EXPECT_LT(s["triangulate"]["p_mpjpe_mm"].get<double>(), 30.0);
  EXPECT_GT(s["triangulate"]["coverage"].get<double>(), 0.9);
  // The views: a PNG still, the HTML viewer, TRC and C3D exports, all written.
  ASSERT_TRUE(s.contains("views"));
  ASSERT_EQ(s["views"]["stills"].size(), 1u);
  for (const std::string& p : {s["views"]["stills"][0].get<std::string>(), s["views"]["html"].get<std::string>(),
                              s["views"]["exports"][0].get<std::string>(), s["views"]["exports"][1].get<std::string>()}) {
    ASSERT_TRUE(PathExists(p)) << p;
    EXPECT_GT(std::filesystem::file_size(p), 1000u) << p;
  }
  EXPECT_EQ(ReadFile(s["views"]["stills"][0].get<std::string>()).substr(1, 3), "PNG");
  EXPECT_EQ(ReadFile(s["views"]["exports"][0].get<std::string>()).substr(0, 12), "PathFileType");
#ifdef TRIPOSE_HAVE_TORCH
  ASSERT_TRUE(s.contains("lifter"));
  EXPECT_TRUE(s["train"]["stopped_by_time_budget"].get<bool>());
  EXPECT_EQ(s["train"]["steps"].get<int64_t>(), 1);
  EXPECT_TRUE(PathExists(JoinPath(o.out_dir, "model/last.pt")));
  const double mpjpe = s["lifter"]["mpjpe_mm"].get<double>();
  EXPECT_TRUE(std::isfinite(mpjpe) && mpjpe > 0) << mpjpe;
#else
  EXPECT_FALSE(s.contains("lifter"));
#endif
  // A second run into the same folder works (the training step used to
  // refuse the previous demo's model) and gives the same calibration.
  const Json again = RunDemoImpl(o);
  EXPECT_NEAR(again["calibrate"]["rotation_error_median_deg"].get<double>(),
              s["calibrate"]["rotation_error_median_deg"].get<double>(), 1e-7);  // 2 threads: equal to ~1e-11
  for (const auto& e : std::filesystem::recursive_directory_iterator(o.out_dir)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
    EXPECT_EQ(e.path().filename().string().find(".staging."), std::string::npos) << e.path();
  }
  std::filesystem::remove_all(o.out_dir);
}

TEST(Demo, RejectsBadOptions) {
  DemoOptions o;
  o.train_minutes = 0;
  EXPECT_THROW(o.Check(), Error);
  o = DemoOptions();
  o.threads = 0;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace tripose
