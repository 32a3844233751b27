#include "tripose/core/filtering.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <sstream>

#include "tripose/core/error.h"

namespace tripose {

namespace {

constexpr int64_t kMinRun = 4;

double DcGain(const Biquad& q) { return (q.b0 + q.b1 + q.b2) / (1.0 + q.a1 + q.a2); }

// One pass (transposed direct form II) with states starting at the steady
// state of a constant input `level` (0: zero state).
void Pass(const std::vector<Biquad>& sections, double level, std::vector<double>* x) {
  double in_level = level;
  for (const Biquad& q : sections) {
    const double g = DcGain(q);
    double z2 = (q.b2 - q.a2 * g) * in_level;
    double z1 = (q.b1 - q.a1 * g) * in_level + z2;
    for (double& v : *x) {
      const double in = v;
      const double y = q.b0 * in + z1;
      z1 = q.b1 * in - q.a1 * y + z2;
      z2 = q.b2 * in - q.a2 * y;
      v = y;
    }
    in_level *= g;
  }
}

bool Present(const JointArray& a, int64_t f, int j) {
  const float* p = a.at(f, j);
  for (int c = 0; c < a.channels; ++c)
    if (!std::isfinite(p[c])) return false;
  return true;
}

// Natural cubic spline through (t_i, y_i), t increasing, evaluated at `at`
// (inside [t_0, t_last]).
std::vector<double> NaturalSpline(const std::vector<double>& t, const std::vector<double>& y,
                                  const std::vector<double>& at) {
  const size_t m = t.size();
  std::vector<double> M(m, 0.0);
  if (m >= 3) {
    // Thomas algorithm on the interior second derivatives.
    const size_t n = m - 2;
    std::vector<double> diag(n), upper(n), rhs(n);
    for (size_t k = 0; k < n; ++k) {
      const size_t i = k + 1;
      const double h0 = t[i] - t[i - 1], h1 = t[i + 1] - t[i];
      diag[k] = 2.0 * (h0 + h1);
      upper[k] = h1;
      rhs[k] = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
    }
    for (size_t k = 1; k < n; ++k) {
      const double lower = t[k + 1] - t[k];  // h_{i-1} of row k
      const double w = lower / diag[k - 1];
      diag[k] -= w * upper[k - 1];
      rhs[k] -= w * rhs[k - 1];
    }
    for (size_t k = n; k-- > 0;) {
      const double next = k + 1 < n ? M[k + 2] : 0.0;
      M[k + 1] = (rhs[k] - upper[k] * next) / diag[k];
    }
  }
  std::vector<double> out;
  out.reserve(at.size());
  for (double x : at) {
    size_t i = static_cast<size_t>(std::upper_bound(t.begin(), t.end(), x) - t.begin());
    i = std::clamp<size_t>(i, 1, m - 1) - 1;
    const double h = t[i + 1] - t[i], a = (t[i + 1] - x) / h, b = (x - t[i]) / h;
    out.push_back(a * y[i] + b * y[i + 1] + ((a * a * a - a) * M[i] + (b * b * b - b) * M[i + 1]) * h * h / 6.0);
  }
  return out;
}

}  // namespace

std::vector<Biquad> ButterworthLowPass(int order, double cutoff_hz, double fps) {
  TRIPOSE_CHECK(order >= 1 && order <= 8, "Butterworth: order must be in [1, 8], got " << order);
  TRIPOSE_CHECK(std::isfinite(fps) && fps > 0, "Butterworth: fps must be positive, got " << fps);
  TRIPOSE_CHECK(std::isfinite(cutoff_hz) && cutoff_hz > 0 && cutoff_hz < 0.5 * fps,
                "Butterworth: the cutoff must be in (0, fps/2) = (0, " << 0.5 * fps << ") Hz, got " << cutoff_hz);
  const double wc = std::tan(M_PI * cutoff_hz / fps);
  std::vector<Biquad> out;
  for (int k = 0; k < order / 2; ++k) {
    // The pole pair exp(i pi (2k + N + 1) / 2N) * wc and its conjugate.
    const std::complex<double> p = wc * std::polar(1.0, M_PI * (2.0 * k + order + 1) / (2.0 * order));
    const double re = p.real(), mag2 = std::norm(p);
    const double a0 = 1.0 - 2.0 * re + mag2;
    Biquad q;
    q.b0 = wc * wc / a0;
    q.b1 = 2.0 * wc * wc / a0;
    q.b2 = wc * wc / a0;
    q.a1 = (2.0 * mag2 - 2.0) / a0;
    q.a2 = (1.0 + 2.0 * re + mag2) / a0;
    out.push_back(q);
  }
  if (order % 2 == 1) {
    Biquad q;  // wc / (s + wc)
    q.b0 = q.b1 = wc / (1.0 + wc);
    q.a1 = (wc - 1.0) / (1.0 + wc);
    out.push_back(q);
  }
  return out;
}

void FilterForward(const std::vector<Biquad>& sections, std::vector<double>* x) { Pass(sections, 0.0, x); }

std::vector<double> FiltFilt(const std::vector<Biquad>& sections, const std::vector<double>& x) {
  const int64_t n = static_cast<int64_t>(x.size());
  TRIPOSE_CHECK(n >= 2, "filtfilt: needs at least 2 samples, got " << n);
  const int64_t pad = std::min<int64_t>(3 * (2 * static_cast<int64_t>(sections.size()) + 1), n - 1);
  std::vector<double> e;
  e.reserve(static_cast<size_t>(n + 2 * pad));
  for (int64_t i = pad; i >= 1; --i) e.push_back(2.0 * x[0] - x[i]);
  e.insert(e.end(), x.begin(), x.end());
  for (int64_t i = 1; i <= pad; ++i) e.push_back(2.0 * x[n - 1] - x[n - 1 - i]);
  Pass(sections, e.front(), &e);
  std::reverse(e.begin(), e.end());
  Pass(sections, e.front(), &e);
  std::reverse(e.begin(), e.end());
  return {e.begin() + pad, e.begin() + pad + n};
}

GapInterpolation ParseGapInterpolation(const std::string& name, const std::string& what) {
  if (name == "linear") return GapInterpolation::kLinear;
  if (name == "cubic") return GapInterpolation::kCubic;
  TRIPOSE_FAIL(what << ": unknown interpolation '" << name << "' (linear or cubic)");
}

const char* GapInterpolationName(GapInterpolation g) { return g == GapInterpolation::kLinear ? "linear" : "cubic"; }

void PoseFilterOptions::Check() const {
  TRIPOSE_CHECK(std::isfinite(fps) && fps > 0, "filter: the fps must be positive, got " << fps);
  TRIPOSE_CHECK(fill_gaps >= 0 && fill_gaps <= 1000000, "filter: fill_gaps must be in [0, 1e6] frames, got " << fill_gaps);
  TRIPOSE_CHECK(std::isfinite(cutoff_hz) && cutoff_hz >= 0, "filter: the cutoff must be >= 0 Hz, got " << cutoff_hz);
  if (cutoff_hz > 0) ButterworthLowPass(order, cutoff_hz, fps);  // checks order and cutoff < fps/2
}

std::string PoseFilterOptions::Describe() const {
  std::ostringstream os;
  if (cutoff_hz > 0)
    os << "Butterworth order " << order << ", " << cutoff_hz << " Hz at " << fps << " fps, zero lag";
  else
    os << "no low-pass";
  if (fill_gaps > 0)
    os << "; gaps <= " << fill_gaps << " frames filled (" << GapInterpolationName(interpolation) << ")";
  else
    os << "; no gap filling";
  return os.str();
}

std::string PoseFilterStats::BriefReport() const {
  std::ostringstream os;
  os << gaps_filled << " gaps filled (" << samples_filled << " joint samples), " << gaps_left
     << " longer gaps left missing; " << runs_filtered << " runs low-passed";
  if (runs_too_short) os << ", " << runs_too_short << " runs under " << kMinRun << " frames left unfiltered";
  return os.str();
}

JointArray FilterPoses(const JointArray& poses, const PoseFilterOptions& options, PoseFilterStats* stats) {
  options.Check();
  PoseFilterStats st;
  JointArray out = poses;
  const std::vector<Biquad> sections =
      options.cutoff_hz > 0 ? ButterworthLowPass(options.order, options.cutoff_hz, options.fps) : std::vector<Biquad>{};
  const int64_t F = poses.frames;
  const int C = poses.channels;
  std::vector<char> present(static_cast<size_t>(F));
  for (int j = 0; j < poses.joints; ++j) {
    std::vector<int64_t> known;
    for (int64_t f = 0; f < F; ++f) {
      present[f] = Present(poses, f, j) ? 1 : 0;
      if (present[f]) known.push_back(f);
    }
    st.samples_present += static_cast<int64_t>(known.size());
    // Runs of present samples, each low-passed alone.
    for (int64_t f = 0; f < F && !sections.empty();) {
      if (!present[f]) {
        ++f;
        continue;
      }
      int64_t e = f;
      while (e < F && present[e]) ++e;
      if (e - f < kMinRun) {
        ++st.runs_too_short;
      } else {
        ++st.runs_filtered;
        for (int c = 0; c < C; ++c) {
          std::vector<double> x;
          x.reserve(static_cast<size_t>(e - f));
          for (int64_t r = f; r < e; ++r) x.push_back(out(r, j, c));
          const std::vector<double> y = FiltFilt(sections, x);
          for (int64_t r = f; r < e; ++r) out(r, j, c) = static_cast<float>(y[static_cast<size_t>(r - f)]);
        }
      }
      f = e;
    }
    // Interior gaps, filled through the (filtered) present samples.
    std::vector<int64_t> fill;
    for (size_t k = 1; k < known.size(); ++k) {
      const int64_t gap = known[k] - known[k - 1] - 1;
      if (gap <= 0) continue;
      if (gap <= options.fill_gaps) {
        ++st.gaps_filled;
        for (int64_t f = known[k - 1] + 1; f < known[k]; ++f) fill.push_back(f);
      } else {
        ++st.gaps_left;
      }
    }
    if (fill.empty()) continue;
    const std::vector<double> t(known.begin(), known.end()), at(fill.begin(), fill.end());
    for (int c = 0; c < C; ++c) {
      std::vector<double> y;
      y.reserve(known.size());
      for (int64_t f : known) y.push_back(out(f, j, c));
      std::vector<double> v;
      if (options.interpolation == GapInterpolation::kCubic) {
        v = NaturalSpline(t, y, at);
      } else {
        for (double x : at) {
          const size_t i = static_cast<size_t>(std::upper_bound(t.begin(), t.end(), x) - t.begin()) - 1;
          const double w = (x - t[i]) / (t[i + 1] - t[i]);
          v.push_back((1 - w) * y[i] + w * y[i + 1]);
        }
      }
      for (size_t k = 0; k < fill.size(); ++k) out(fill[k], j, c) = static_cast<float>(v[k]);
    }
    st.samples_filled += static_cast<int64_t>(fill.size());
  }
  if (stats) *stats = st;
  return out;
}

}  // namespace tripose
