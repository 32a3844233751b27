// `tripose filter`: gap filling and zero-lag Butterworth low-pass of a 3D
// pose sequence (core/filtering.h), as Pose2Sim's filtering step. Reads an
// (F,J,3) .npy (metres, NaN = missing), writes the filtered .npy and a JSON
// report beside it (OUT.npy.filter.json: the filter, its counts).
#pragma once

#include <string>

#include "tripose/core/filtering.h"

namespace tripose {

struct FilterOptions {
  std::string poses;    // input (F,J,3) .npy
  std::string out;      // output .npy (not the input)
  std::string capture;  // optional: the fps from this capture
  PoseFilterOptions filter;  // filter.fps 0: from --capture, else an error
  void Check() const;
};

struct FilterResult {
  int64_t frames = 0;
  int joints = 0;
  PoseFilterStats stats;
  std::string description;
  std::string BriefReport() const;
};

FilterResult RunFilterImpl(const FilterOptions& options);

}  // namespace tripose
