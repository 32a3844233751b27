// Whitespace tokenizer with line numbers, shared by the BVH and ASF/AMC
// readers so that every parse error names "<file>:<line>".
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tripose {

struct MocapToken {
  std::string text;
  int line = 0;  // 1-based
};

// The largest magnitude a mocap channel, dof or offset value may have: a
// larger value (1e300 cm) is not a recording, and forward kinematics of it
// overflows to infinity.
constexpr double kMaxMocapValue = 1e9;
// BVH frame times outside [kMinFrameTimeS, kMaxFrameTimeS] (10 kHz to
// 0.1 Hz) are errors.
constexpr double kMinFrameTimeS = 1e-4;
constexpr double kMaxFrameTimeS = 10.0;

class MocapTokens {
 public:
  // Splits `text` at whitespace; when `split_braces` is true, '{' and '}'
  // are tokens of their own even when glued to a word. Lines starting with
  // '#' are comments when `hash_comments` is true.
  MocapTokens(const std::string& text, std::string name, bool split_braces, bool hash_comments);

  const std::string& name() const { return name_; }
  bool AtEnd() const { return pos_ >= tokens_.size(); }
  // The line of the current token (the last line of the file at the end).
  int Line() const;
  const std::string& Peek() const;                       // "" at the end
  std::string Next(const char* what);                    // throws at the end, naming `what`
  void Expect(const std::string& word);                  // case-sensitive
  bool ExpectedCaseless(const std::string& word) const;  // Peek() equals word, ignoring case
  double NextNumber(const char* what);                   // finite double, else throws
  int64_t NextInt(const char* what);                     // integer >= 0
  size_t Position() const { return pos_; }
  // Throws Error("<name>:<line>: <message>").
  [[noreturn]] void Fail(const std::string& message) const;
  [[noreturn]] void FailAt(int line, const std::string& message) const;

 private:
  std::string name_;
  std::vector<MocapToken> tokens_;
  size_t pos_ = 0;
  int last_line_ = 1;
};

// Parses a finite double from the whole of `s`; false when it is not one.
bool ParseFiniteDouble(const std::string& s, double* out);
std::string ToLower(std::string s);

}  // namespace tripose
