#include "tripose/io/toml_text.h"

#include <algorithm>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/utf8.h"
#include "tripose/io/calibration_toml.h"

namespace tripose {

toml::value ParseTomlText(const std::string& text, const std::string& name) {
  const int64_t bad = FindInvalidUtf8(text);
  if (bad >= 0) {
    const int64_t line = 1 + std::count(text.begin(), text.begin() + bad, '\n');
    TRIPOSE_FAIL(name << ": invalid TOML (line " << line << ": byte " << bad << " is not valid UTF-8)");
  }
  TRIPOSE_CHECK(text.find('\0') == std::string::npos, name << ": invalid TOML (a NUL byte)");
  try {
    std::istringstream in(text);
    return toml::parse(in, name);
  } catch (const std::exception& e) {
    TRIPOSE_FAIL(name << ": invalid TOML (" << OneLineTomlError(e.what()) << ")");
  }
}

}  // namespace tripose
