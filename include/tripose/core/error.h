// Errors and precondition checks shared by every layer.
//
// Bad input and violated preconditions throw tripose::Error with a message
// that names the file or field and what was expected. The CLI prints the
// message as one line on stderr and exits non-zero. Numerical outcomes
// ("no solution", "too few inliers") are data, never exceptions.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace tripose {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace tripose

// TRIPOSE_CHECK(cond, "message " << value): throws tripose::Error when cond is false.
#define TRIPOSE_CHECK(cond, msg)                       \
  do {                                                 \
    if (!(cond)) {                                     \
      std::ostringstream tripose_check_os_;            \
      tripose_check_os_ << msg;                        \
      throw ::tripose::Error(tripose_check_os_.str()); \
    }                                                  \
  } while (0)

#define TRIPOSE_FAIL(msg) TRIPOSE_CHECK(false, msg)

// TRIPOSE_REQUIRE(cond, failure, "message " << value): in a function that
// returns bool and reports an outcome of the data through `std::string*
// failure` (the "numerical outcomes are data" rule above), sets *failure and
// returns false when cond is false.
#define TRIPOSE_REQUIRE(cond, failure, msg)   \
  do {                                        \
    if (!(cond)) {                            \
      std::ostringstream tripose_require_os_; \
      tripose_require_os_ << msg;             \
      *(failure) = tripose_require_os_.str(); \
      return false;                           \
    }                                         \
  } while (0)
