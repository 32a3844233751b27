// Test helper: the message of the tripose::Error that f throws ("" when it
// throws none).
#pragma once

#include <functional>
#include <string>

#include "tripose/core/error.h"

namespace tripose::testing {

inline std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace tripose::testing
