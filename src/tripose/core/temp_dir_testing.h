// Test helper: temporary folders that are removed when the test program ends,
// unless a test failed (then they are kept, to inspect).
#pragma once

#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

namespace tripose::testing {

inline std::vector<std::string>& KeptTempDirs() {
  static std::vector<std::string> dirs;
  return dirs;
}

class RemoveTempDirsUnlessFailed : public ::testing::Environment {
 public:
  void TearDown() override {
    if (::testing::UnitTest::GetInstance()->Failed()) return;
    for (const std::string& d : KeptTempDirs()) {
      std::error_code ec;
      std::filesystem::remove_all(d, ec);
    }
  }
};

// One registration per test program (an inline variable is initialised once).
inline ::testing::Environment* const kRemoveTempDirsUnlessFailed =
    ::testing::AddGlobalTestEnvironment(new RemoveTempDirsUnlessFailed);

// A new folder /tmp/tripose_<prefix>_XXXXXX.
inline std::string NewTempDir(const std::string& prefix) {
  std::string tmpl = "/tmp/tripose_" + prefix + "_XXXXXX";
  const char* d = mkdtemp(tmpl.data());
  EXPECT_NE(d, nullptr) << tmpl;
  if (!d) return "/tmp";
  KeptTempDirs().push_back(d);
  return d;
}

}  // namespace tripose::testing
