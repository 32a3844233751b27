#include "tripose/pipeline/bench.h"

#include <cmath>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tripose/core/error.h"

namespace tripose {
namespace {

TEST(BenchLifter, RunsAndTrains) {
#ifndef TRIPOSE_HAVE_TORCH
  GTEST_SKIP() << "built without LibTorch";
#else
  for (const char* model : {"gru", "tcn", "single"}) {
    BenchLifterOptions o;
    o.model = model;
    o.hidden = 16;
    o.window = 9;
    o.batch = 4;
    o.threads = 1;
    o.warmup = 1;
    o.iters = 15;
    o.infer_iters = 2;
    BenchLifterResult r = RunBenchLifterImpl(o);
    EXPECT_GT(r.train_samples_per_s, 0.0) << model;
    EXPECT_GT(r.infer_samples_per_s, 0.0) << model;
    EXPECT_TRUE(std::isfinite(r.train_samples_per_s) && std::isfinite(r.infer_samples_per_s));
    // Adam on one fixed batch: the loss falls.
    EXPECT_LT(r.last_loss, 0.95 * r.first_loss) << model;
    auto j = nlohmann::json::parse(r.ToJson());
    EXPECT_DOUBLE_EQ(j.at("train_samples_per_s").get<double>(), r.train_samples_per_s);
    EXPECT_EQ(j.at("window").get<int64_t>(), std::string(model) == "single" ? 1 : 9);
    EXPECT_GT(j.at("parameters").get<int64_t>(), 1000);
  }
  BenchLifterOptions bad;
  bad.model = "tcn";
  bad.window = 10;  // not a power of 3
  EXPECT_THROW(RunBenchLifterImpl(bad), Error);
#endif
}

TEST(BenchLifter, RejectsBadOptions) {
  BenchLifterOptions o;
  o.batch = 0;
  EXPECT_THROW(o.Check(), Error);
  o = BenchLifterOptions{};
  o.model = "lstm";
  EXPECT_THROW(RunBenchLifterImpl(o), Error);
}

}  // namespace
}  // namespace tripose
