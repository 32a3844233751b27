#include "tripose/core/json.h"

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose {

Json ParseJson(const std::string& text, const std::string& name) {
  try {
    return Json::parse(text);
  } catch (const Json::exception& e) {
    TRIPOSE_FAIL(name << ": invalid JSON (" << e.what() << ")");
  }
}

Json ReadJsonFile(const std::string& path) { return ParseJson(ReadFile(path), path); }

void WriteJsonFile(const std::string& path, const Json& j) { WriteFileAtomic(path, j.dump(1) + "\n"); }

const Json& RequireField(const Json& j, const std::string& key, const std::string& where) {
  TRIPOSE_CHECK(j.is_object(), where << ": expected a JSON object");
  auto it = j.find(key);
  TRIPOSE_CHECK(it != j.end(), where << ": missing field '" << key << "'");
  return *it;
}

double RequireNumber(const Json& j, const std::string& key, const std::string& where) {
  const Json& v = RequireField(j, key, where);
  TRIPOSE_CHECK(v.is_number(), where << ": field '" << key << "' must be a number");
  return v.get<double>();
}

std::string RequireString(const Json& j, const std::string& key, const std::string& where) {
  const Json& v = RequireField(j, key, where);
  TRIPOSE_CHECK(v.is_string(), where << ": field '" << key << "' must be a string");
  return v.get<std::string>();
}

}  // namespace tripose
