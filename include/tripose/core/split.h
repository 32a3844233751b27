// Small string helpers for command-line lists.
#pragma once

#include <string>
#include <vector>

namespace tripose {

// "a,b,,c" -> {"a","b","c"} (empty items dropped, spaces trimmed).
inline std::vector<std::string> SplitComma(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  auto flush = [&] {
    size_t b = cur.find_first_not_of(' '), e = cur.find_last_not_of(' ');
    if (b != std::string::npos) out.push_back(cur.substr(b, e - b + 1));
    cur.clear();
  };
  for (char c : s) {
    if (c == ',')
      flush();
    else
      cur += c;
  }
  flush();
  return out;
}

}  // namespace tripose
