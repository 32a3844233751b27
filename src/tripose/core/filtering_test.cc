#include "tripose/core/filtering.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "tripose/core/error_testing.h"

namespace tripose {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Amplitude and phase (radians) of the sinusoid of frequency f in x[from..]
// by least squares on sin and cos.
void FitSinusoid(const std::vector<double>& x, double f, double fps, size_t from, double* amplitude, double* phase) {
  double ss = 0, cc = 0, sc = 0, xs = 0, xc = 0;
  for (size_t i = from; i < x.size(); ++i) {
    const double w = 2 * M_PI * f * static_cast<double>(i) / fps;
    const double s = std::sin(w), c = std::cos(w);
    ss += s * s;
    cc += c * c;
    sc += s * c;
    xs += x[i] * s;
    xc += x[i] * c;
  }
  const double det = ss * cc - sc * sc;
  const double a = (xs * cc - xc * sc) / det, b = (xc * ss - xs * sc) / det;  // x ~ a sin + b cos
  *amplitude = std::hypot(a, b);
  *phase = std::atan2(b, a);
}

std::vector<double> Sinusoid(double f, double fps, size_t n) {
  std::vector<double> x(n);
  for (size_t i = 0; i < n; ++i) x[i] = std::sin(2 * M_PI * f * static_cast<double>(i) / fps);
  return x;
}

// The Butterworth magnitude of the bilinear design, from its definition.
double ButterworthGain(double f, double fc, double fps, int order) {
  const double r = std::tan(M_PI * f / fps) / std::tan(M_PI * fc / fps);
  return 1.0 / std::sqrt(1.0 + std::pow(r, 2 * order));
}

TEST(Butterworth, OnePassHasTheButterworthMagnitude) {
  const double fps = 100, fc = 6;
  for (int order : {1, 2, 3, 4, 5}) {
    const std::vector<Biquad> q = ButterworthLowPass(order, fc, fps);
    EXPECT_EQ(q.size(), static_cast<size_t>((order + 1) / 2));
    for (double f : {0.5, 3.0, 6.0, 10.0, 20.0}) {
      std::vector<double> x = Sinusoid(f, fps, 6000);
      FilterForward(q, &x);
      double amp = 0, ph = 0;
      FitSinusoid(x, f, fps, 2000, &amp, &ph);
      EXPECT_NEAR(amp, ButterworthGain(f, fc, fps, order), 2e-3) << "order " << order << ", " << f << " Hz";
    }
  }
}

TEST(Butterworth, ForwardBackwardHasNoLagAndTheSquaredMagnitude) {
  const double fps = 50, fc = 6;
  const std::vector<Biquad> q = ButterworthLowPass(4, fc, fps);
  for (double f : {1.0, 4.0, 6.0, 9.0}) {
    const std::vector<double> x = Sinusoid(f, fps, 2000);
    const std::vector<double> y = FiltFilt(q, x);
    double amp = 0, ph = 0;
    FitSinusoid(y, f, fps, 0, &amp, &ph);
    const double g = ButterworthGain(f, fc, fps, 4);
    EXPECT_NEAR(amp, g * g, 5e-3) << f << " Hz";
    EXPECT_NEAR(ph, 0.0, 1e-2) << f << " Hz: the output lags";
  }
  // -6 dB at the cutoff (0.5 in amplitude).
  double amp = 0, ph = 0;
  FitSinusoid(FiltFilt(q, Sinusoid(fc, fps, 3000)), fc, fps, 0, &amp, &ph);
  EXPECT_NEAR(amp, 0.5, 5e-3);
}

TEST(Butterworth, AConstantAndALinePassUnchangedToTheEnds) {
  const std::vector<Biquad> q = ButterworthLowPass(4, 6, 60);
  const std::vector<double> c(50, 1.75);
  for (double v : FiltFilt(q, c)) EXPECT_NEAR(v, 1.75, 1e-9);
  std::vector<double> line(80);
  for (size_t i = 0; i < line.size(); ++i) line[i] = 0.3 + 0.02 * static_cast<double>(i);
  const std::vector<double> y = FiltFilt(q, line);
  for (size_t i = 0; i < line.size(); ++i) EXPECT_NEAR(y[i], line[i], 2e-3) << i;
}

TEST(Butterworth, BadArgumentsAreErrors) {
  EXPECT_NE(testing::ErrorOf([&] { (void)ButterworthLowPass(4, 30, 50); }).find("cutoff must be in (0, fps/2)"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { (void)ButterworthLowPass(0, 6, 50); }).find("order must be in [1, 8]"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { (void)ButterworthLowPass(4, 6, 0); }).find("fps must be positive"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { (void)ParseGapInterpolation("spline", "x"); }).find("unknown interpolation 'spline'"), std::string::npos);
}

// One joint on a smooth path (x = sin, y = cos, z = 1), others missing.
JointArray Path(int64_t frames, double fps) {
  JointArray a(frames, 2, 3, std::numeric_limits<float>::quiet_NaN());
  for (int64_t f = 0; f < frames; ++f) {
    const double t = static_cast<double>(f) / fps;
    a(f, 0, 0) = static_cast<float>(std::sin(2 * M_PI * 0.7 * t));
    a(f, 0, 1) = static_cast<float>(std::cos(2 * M_PI * 0.7 * t));
    a(f, 0, 2) = 1.f;
  }
  return a;
}

TEST(FilterPoses, FillsShortGapsLeavesLongOnesAndTheEnds) {
  const double fps = 50;
  const JointArray truth = Path(200, fps);
  JointArray a = truth;
  auto hide = [&](int64_t f0, int64_t f1) {
    for (int64_t f = f0; f < f1; ++f)
      for (int c = 0; c < 3; ++c) a(f, 0, c) = std::numeric_limits<float>::quiet_NaN();
  };
  hide(0, 5);      // leading: stays
  hide(40, 48);    // 8 frames: filled
  hide(100, 130);  // 30 frames: stays
  hide(196, 200);  // trailing: stays
  PoseFilterOptions o;
  o.fps = fps;
  o.cutoff_hz = 0;
  o.fill_gaps = 10;
  for (GapInterpolation g : {GapInterpolation::kCubic, GapInterpolation::kLinear}) {
    o.interpolation = g;
    PoseFilterStats st;
    const JointArray out = FilterPoses(a, o, &st);
    EXPECT_EQ(st.gaps_filled, 1);
    EXPECT_EQ(st.samples_filled, 8);
    EXPECT_EQ(st.gaps_left, 1);
    double worst = 0;
    for (int64_t f = 40; f < 48; ++f)
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(static_cast<double>(out(f, 0, c) - truth(f, 0, c))));
    // A spline through the smooth path is far closer than a chord.
    EXPECT_LT(worst, g == GapInterpolation::kCubic ? 2e-3 : 6e-2) << GapInterpolationName(g);
    EXPECT_GT(worst, g == GapInterpolation::kCubic ? 0.0 : 1e-2) << GapInterpolationName(g);
    for (int64_t f : {0, 4, 100, 129, 196, 199}) EXPECT_TRUE(std::isnan(out(f, 0, 0))) << f;
    for (int64_t f = 0; f < 200; ++f) EXPECT_TRUE(std::isnan(out(f, 1, 0))) << "the missing joint stays missing";
  }
}

TEST(FilterPoses, LowPassLowersTheErrorOfANoisyTrajectory) {
  // A walking-like path: 1.2 m/s forward, 2 Hz vertical bob, 1 Hz sway, plus
  // 15 mm Gaussian noise per coordinate at 50 fps.
  const double fps = 50;
  const int64_t F = 500;
  std::mt19937 rng(4);
  std::normal_distribution<double> noise(0.0, 0.015);
  JointArray truth(F, 1, 3), noisy(F, 1, 3);
  for (int64_t f = 0; f < F; ++f) {
    const double t = static_cast<double>(f) / fps;
    const double p[3] = {1.2 * t, 0.05 * std::sin(2 * M_PI * 1.0 * t), 0.9 + 0.03 * std::sin(2 * M_PI * 2.0 * t)};
    for (int c = 0; c < 3; ++c) {
      truth(f, 0, c) = static_cast<float>(p[c]);
      noisy(f, 0, c) = static_cast<float>(p[c] + noise(rng));
    }
  }
  auto rms = [&](const JointArray& a) {
    double s = 0;
    for (int64_t f = 0; f < F; ++f)
      for (int c = 0; c < 3; ++c) s += std::pow(a(f, 0, c) - truth(f, 0, c), 2);
    return std::sqrt(s / (3.0 * F));
  };
  PoseFilterOptions o;
  o.fps = fps;
  o.cutoff_hz = 6;
  PoseFilterStats st;
  const JointArray out = FilterPoses(noisy, o, &st);
  const double before = rms(noisy), after = rms(out);
  std::printf("[filter] 15 mm noise at 50 fps, Butterworth 4 / 6 Hz: RMS %.2f -> %.2f mm\n", 1e3 * before, 1e3 * after);
  EXPECT_EQ(st.runs_filtered, 1);
  EXPECT_LT(after, 0.5 * before);
}

TEST(FilterPoses, ShortRunsAreCountedAndLeftAlone) {
  JointArray a(20, 1, 3, std::numeric_limits<float>::quiet_NaN());
  for (int64_t f = 5; f < 8; ++f)
    for (int c = 0; c < 3; ++c) a(f, 0, c) = static_cast<float>(f + c);
  PoseFilterOptions o;
  o.fps = 30;
  o.fill_gaps = 0;
  PoseFilterStats st;
  const JointArray out = FilterPoses(a, o, &st);
  EXPECT_EQ(st.runs_too_short, 1);
  EXPECT_EQ(st.runs_filtered, 0);
  for (int64_t f = 5; f < 8; ++f) EXPECT_EQ(out(f, 0, 0), a(f, 0, 0));
  o.fps = 0;
  EXPECT_NE(testing::ErrorOf([&] { (void)FilterPoses(a, o); }).find("fps must be positive"), std::string::npos);
}

}  // namespace
}  // namespace tripose
