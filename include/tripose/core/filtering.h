// Filtering and gap filling of joint trajectories, as in Pose2Sim's
// filtering step: a zero-lag Butterworth low-pass and interpolation of
// short gaps.
//
// Butterworth design: the analog prototype of order N, cutoff prewarped
// (Omega_c = tan(pi f_c / f_s)), mapped by the bilinear transform
// s = (z - 1) / (z + 1) into second-order sections (one first-order section
// for odd N), each of unit gain at DC. |H(f)|^2 = 1 / (1 + (tan(pi f / f_s) /
// tan(pi f_c / f_s))^(2N)): -3 dB at f_c for one pass.
//
// Zero lag: the sections run forward, then backward over the reversed
// output (filtfilt), so the phase cancels and the magnitude is squared
// (-6 dB at f_c, 2N-th order roll-off). The ends are padded by the odd
// extension of 3 (2 S + 1) samples (S: sections; fewer for short runs) and
// each section starts in its steady state for the first padded sample, so a
// constant passes unchanged from the first frame.
//
// Missing samples (NaN in any coordinate of a joint) split a joint's
// trajectory into runs; each run is low-passed alone (a run shorter than 4
// frames is left as it is, counted). Then gaps of at most `fill_gaps`
// frames between two present samples are filled, linearly or by a natural
// cubic spline, through the FILTERED samples: a spline through raw noisy
// samples swings far into a gap (measured: a 10-frame gap after a noisy
// two-view joint dived 2 m), one through smoothed samples does not. Leading
// and trailing gaps, and longer ones, stay missing.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tripose/core/joint_array.h"

namespace tripose {

// One second-order section y = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) x.
struct Biquad {
  double b0 = 1, b1 = 0, b2 = 0, a1 = 0, a2 = 0;
};

// Butterworth low-pass of `order` (1..8) with cutoff `cutoff_hz` for samples
// at `fps` (0 < cutoff < fps / 2). Throws on bad arguments.
std::vector<Biquad> ButterworthLowPass(int order, double cutoff_hz, double fps);

// One pass of the sections over x, in place, from zero state.
void FilterForward(const std::vector<Biquad>& sections, std::vector<double>* x);

// Zero-lag (forward-backward) filtering of x, padded as above; x.size() >= 2.
std::vector<double> FiltFilt(const std::vector<Biquad>& sections, const std::vector<double>& x);

enum class GapInterpolation { kLinear, kCubic };

// "linear" | "cubic"; throws otherwise (the message names `what`).
GapInterpolation ParseGapInterpolation(const std::string& name, const std::string& what);
const char* GapInterpolationName(GapInterpolation g);

struct PoseFilterOptions {
  double fps = 0;          // frames per second of the poses (> 0)
  int order = 4;           // Butterworth order (Pose2Sim's default 4)
  double cutoff_hz = 6.0;  // Butterworth cutoff; 0: no low-pass (gap filling only)
  int fill_gaps = 10;      // fill gaps of at most this many frames (0: none)
  GapInterpolation interpolation = GapInterpolation::kLinear;  // measured better than cubic next to noisy samples (docs/export_and_render.md)
  void Check() const;
  std::string Describe() const;  // "Butterworth order 4, 6 Hz, zero lag; gaps <= 10 frames filled (linear)"
};

struct PoseFilterStats {
  int64_t samples_present = 0;  // joint samples present in the input
  int64_t samples_filled = 0;   // joint samples filled by interpolation
  int64_t gaps_filled = 0;      // gaps filled
  int64_t gaps_left = 0;        // interior gaps longer than fill_gaps (left missing)
  int64_t runs_filtered = 0;    // runs low-passed
  int64_t runs_too_short = 0;   // runs under 4 frames, left unfiltered
  std::string BriefReport() const;
};

// Fills and filters every joint and channel of `poses` (frames x joints x
// channels; a joint is present in a frame when all its channels are finite).
JointArray FilterPoses(const JointArray& poses, const PoseFilterOptions& options, PoseFilterStats* stats = nullptr);

}  // namespace tripose
