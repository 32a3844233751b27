#include "tripose/core/progress.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>

#include "tripose/core/error.h"

namespace tripose {
namespace {

int CountLines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

TEST(Progress, LinesModePrintsEveryStepAndFinishes) {
  std::ostringstream os;
  ProgressOptions o;
  o.style = ProgressOptions::Style::kLines;
  o.percent_step = 25;
  {
    ProgressBar bar("work", 100, o, &os);
    for (int i = 1; i <= 100; ++i) bar.Update(i, "loss 0.5");
    bar.Finish();
    // 25%, 50%, 75% lines from Update, the 100% line from Finish.
    EXPECT_EQ(bar.writes(), 4);
  }
  const std::string out = os.str();
  EXPECT_EQ(CountLines(out), 4);
  EXPECT_NE(out.find(" 25%"), std::string::npos);
  EXPECT_NE(out.find("100%"), std::string::npos);
  EXPECT_NE(out.find("loss 0.5"), std::string::npos);
  EXPECT_NE(out.find("ETA"), std::string::npos);
  EXPECT_EQ(out.find('\r'), std::string::npos);
}

TEST(Progress, JumpsOverSeveralStepsPrintOnce) {
  std::ostringstream os;
  ProgressOptions o;
  o.style = ProgressOptions::Style::kLines;
  o.percent_step = 10;
  ProgressBar bar("x", 10, o, &os);
  bar.Update(7);  // crosses 10..70%: a single line
  EXPECT_EQ(bar.writes(), 1);
  bar.Update(8);
  EXPECT_EQ(bar.writes(), 2);
  bar.Finish();
  EXPECT_EQ(bar.writes(), 3);
  bar.Finish();  // idempotent
  EXPECT_EQ(bar.writes(), 3);
}

TEST(Progress, TerminalModeRedrawsInPlace) {
  std::ostringstream os;
  ProgressOptions o;
  o.style = ProgressOptions::Style::kTerminal;
  o.redraw_seconds = 0;
  ProgressBar bar("t", 5, o, &os);
  for (int i = 1; i <= 5; ++i) bar.Update(i);
  bar.Finish();
  const std::string out = os.str();
  EXPECT_EQ(std::count(out.begin(), out.end(), '\r'), 6);
  EXPECT_EQ(CountLines(out), 1);
}

TEST(Progress, EtaFromRateAndSilentMode) {
  std::ostringstream os;
  ProgressOptions o;
  o.style = ProgressOptions::Style::kSilent;
  ProgressBar bar("s", 4, o, &os);
  EXPECT_LT(bar.EtaSeconds(), 0);
  bar.Update(2);
  // Half done: the ETA equals the elapsed time at the moment it is asked.
  const double before = bar.ElapsedSeconds();
  const double eta = bar.EtaSeconds();
  const double after = bar.ElapsedSeconds();
  EXPECT_GE(eta, before);
  EXPECT_LE(eta, after);
  bar.Finish();
  EXPECT_TRUE(os.str().empty());
}

TEST(Progress, FormatsDurationsAndRejectsBadOptions) {
  EXPECT_EQ(FormatDuration(5.4), "5s");
  EXPECT_EQ(FormatDuration(185), "3m05s");
  EXPECT_EQ(FormatDuration(3720), "1h02m");
  EXPECT_EQ(FormatDuration(-1), "--");
  ProgressOptions o;
  o.percent_step = 0;
  EXPECT_THROW(ProgressBar("b", 10, o), Error);
  EXPECT_THROW(ProgressBar("b", 0), Error);
}

}  // namespace
}  // namespace tripose
