#include "tripose/io/config_toml.h"

#include <algorithm>
#include <map>
#include <sstream>

#include <toml.hpp>

#include "tripose/core/error.h"
#include "tripose/io/toml_text.h"
#include "tripose/core/utf8.h"
#include "tripose/io/calibration_toml.h"

namespace tripose {

namespace {

size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string Dashes(std::string s) {
  std::replace(s.begin(), s.end(), '_', '-');
  return s;
}

const char* TomlTypeName(const toml::value& v) {
  if (v.is_boolean()) return "a boolean";
  if (v.is_integer()) return "an integer";
  if (v.is_floating()) return "a real number";
  if (v.is_string()) return "a string";
  if (v.is_array()) return "a list";
  if (v.is_table()) return "a table";
  return "a date or time";
}

// Empty when `v` suits `kind`, else what was expected.
std::string Mismatch(const toml::value& v, ConfigKey::Kind kind) {
  switch (kind) {
    case ConfigKey::Kind::kSwitch:
      return v.is_boolean() ? "" : "true or false";
    case ConfigKey::Kind::kInteger:
      return v.is_integer() ? "" : "a whole number";
    case ConfigKey::Kind::kUnsigned:
      return v.is_integer() && v.as_integer() >= 0 ? "" : "a whole number >= 0";
    case ConfigKey::Kind::kReal:
      return v.is_integer() || v.is_floating() ? "" : "a number";
    case ConfigKey::Kind::kText:
      return v.is_string() || v.is_integer() || v.is_floating() ? "" : "a string";
  }
  return "";
}

}  // namespace

std::string NearestName(const std::string& key, const std::vector<std::string>& candidates) {
  std::string best;
  size_t best_d = std::string::npos;
  const std::string k = Dashes(key);
  for (const std::string& c : candidates) {
    const size_t d = EditDistance(k, Dashes(c));
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  const size_t limit = std::max<size_t>(2, key.size() / 3);
  return best_d <= limit ? best : std::string();
}

void ValidateConfigToml(const std::string& text, const std::string& name, const std::vector<ConfigKey>& keys,
                        const std::string& hint) {
  const toml::value data = ParseTomlText(text, name);
  TRIPOSE_CHECK(data.is_table(), name << ": expected TOML keys (flag = value)");
  std::map<std::string, const ConfigKey*> by_name;
  std::vector<std::string> names;
  for (const ConfigKey& k : keys) {
    by_name[k.name] = &k;
    names.push_back(k.name);
  }
  for (const auto& [key, value] : data.as_table()) {
    auto it = by_name.find(key);
    if (it == by_name.end()) {
      TRIPOSE_CHECK(!value.is_table(), name << ": [" << key << "]: sections are not used; write the flags as "
                                            << "top-level keys (" << hint << ")");
      const std::string near = NearestName(key, names);
      TRIPOSE_FAIL(name << ": unknown key '" << key << "'" << (near.empty() ? "" : " (did you mean '" + near + "'?)")
                        << "; " << hint);
    }
    const ConfigKey& k = *it->second;
    std::string expected;
    if (value.is_array() && k.kind != ConfigKey::Kind::kSwitch) {
      if (!k.list) {
        expected = "one value, not a list";
      } else {
        for (const toml::value& e : value.as_array()) {
          const std::string m = Mismatch(e, k.kind);
          if (!m.empty()) {
            expected = "a list of values that are each " + m;
            break;
          }
        }
      }
    } else {
      expected = Mismatch(value, k.kind);
    }
    TRIPOSE_CHECK(expected.empty(), name << ": key '" << key << "' must be " << expected << ", got "
                                         << TomlTypeName(value) << " (" << hint << ")");
  }
}

}  // namespace tripose
