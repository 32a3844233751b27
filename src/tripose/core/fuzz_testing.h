// Shared by the libFuzzer programs (*_fuzz.cc, built with TRIPOSE_FUZZ=ON,
// run by scripts/fuzz.sh). A reader's contract on bad input is to throw
// tripose::Error with a message; anything else (another exception type, a
// crash, a sanitizer report, an allocation far larger than the input
// justifies) is a finding.
#pragma once

#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose::fuzz {

// Runs `f`; tripose::Error is the expected answer to bad input and is
// swallowed (its message must not be empty). Every other exception escapes,
// and libFuzzer reports it as a crash.
template <class F>
void OnlyTriposeErrors(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    if (std::string(e.what()).empty()) std::abort();  // an Error must say what is wrong
  }
}

// A per-process scratch folder for readers that take a path
// ($TMPDIR or /tmp, "tripose_fuzz_<pid>"), created on first use.
inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    std::string d = std::string(tmp && *tmp ? tmp : "/tmp") + "/tripose_fuzz_" + std::to_string(getpid());
    MakeDirs(d);
    return d;
  }();
  return dir;
}

// Writes bytes to ScratchDir()/name (plain write: the fuzz loop is not a
// product output) and returns the path.
inline std::string WriteScratch(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = ScratchDir() + "/" + name;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

// True when every number of a camera a reader accepted is finite.
template <class CameraT>
bool CameraIsFinite(const CameraT& c) {
  for (double d : c.dist)
    if (!std::isfinite(d)) return false;
  return c.K.allFinite() && c.cam_from_world_R.allFinite() && c.cam_from_world_t.allFinite();
}

inline std::string AsString(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

}  // namespace tripose::fuzz
