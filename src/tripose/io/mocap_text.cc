#include "tripose/io/mocap_text.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>

#include "tripose/core/error.h"

namespace tripose {

bool ParseFiniteDouble(const std::string& s, double* out) {
  if (s.empty()) return false;
  // strtod accepts "nan", "inf" and hex floats; mocap files never contain them.
  for (char c : s)
    if (!(std::isdigit(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '+' || c == 'e' || c == 'E'))
      return false;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size() || errno == ERANGE || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

std::string ToLower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

MocapTokens::MocapTokens(const std::string& text, std::string name, bool split_braces, bool hash_comments)
    : name_(std::move(name)) {
  int line = 1;
  bool line_start = true;
  std::string cur;
  int cur_line = 1;
  auto flush = [&] {
    if (!cur.empty()) tokens_.push_back({cur, cur_line});
    cur.clear();
  };
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n') {
      flush();
      ++line;
      line_start = true;
      continue;
    }
    if (line_start && hash_comments && c == '#') {
      while (i + 1 < text.size() && text[i + 1] != '\n') ++i;
      continue;
    }
    if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
      flush();
      continue;
    }
    line_start = false;
    if (split_braces && (c == '{' || c == '}')) {
      flush();
      tokens_.push_back({std::string(1, c), line});
      continue;
    }
    if (cur.empty()) cur_line = line;
    cur.push_back(c);
  }
  flush();
  last_line_ = line;
  if (!text.empty() && text.back() == '\n') last_line_ = std::max(1, line - 1);
}

int MocapTokens::Line() const { return pos_ < tokens_.size() ? tokens_[pos_].line : last_line_; }

const std::string& MocapTokens::Peek() const {
  static const std::string empty;
  return pos_ < tokens_.size() ? tokens_[pos_].text : empty;
}

void MocapTokens::Fail(const std::string& message) const { FailAt(Line(), message); }

void MocapTokens::FailAt(int line, const std::string& message) const {
  throw Error(name_ + ":" + std::to_string(line) + ": " + message);
}

std::string MocapTokens::Next(const char* what) {
  if (AtEnd()) Fail(std::string("unexpected end of file, expected ") + what);
  return tokens_[pos_++].text;
}

void MocapTokens::Expect(const std::string& word) {
  if (AtEnd()) Fail("unexpected end of file, expected '" + word + "'");
  if (tokens_[pos_].text != word) Fail("expected '" + word + "', got '" + tokens_[pos_].text + "'");
  ++pos_;
}

bool MocapTokens::ExpectedCaseless(const std::string& word) const {
  return !AtEnd() && ToLower(tokens_[pos_].text) == ToLower(word);
}

double MocapTokens::NextNumber(const char* what) {
  if (AtEnd()) Fail(std::string("unexpected end of file, expected ") + what);
  double v = 0;
  if (!ParseFiniteDouble(tokens_[pos_].text, &v))
    Fail(std::string("expected ") + what + " (a finite number), got '" + tokens_[pos_].text + "'");
  ++pos_;
  return v;
}

int64_t MocapTokens::NextInt(const char* what) {
  if (AtEnd()) Fail(std::string("unexpected end of file, expected ") + what);
  const std::string& s = tokens_[pos_].text;
  bool ok =
      !s.empty() && s.size() < 19 && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
  if (!ok) Fail(std::string("expected ") + what + " (a non-negative integer), got '" + s + "'");
  ++pos_;
  return std::stoll(s);
}

}  // namespace tripose
