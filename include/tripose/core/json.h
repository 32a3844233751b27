// JSON helpers over nlohmann::json with errors that name the file and field.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace tripose {

using Json = nlohmann::json;

// Parses a JSON file; a syntax error becomes Error("<path>: invalid JSON: ...").
Json ReadJsonFile(const std::string& path);
Json ParseJson(const std::string& text, const std::string& name);
// Pretty-printed (indent 1), atomic.
void WriteJsonFile(const std::string& path, const Json& j);

// Field access that throws Error("<where>: field '<key>' ...") on a missing
// field or a wrong type.
const Json& RequireField(const Json& j, const std::string& key, const std::string& where);
double RequireNumber(const Json& j, const std::string& key, const std::string& where);
std::string RequireString(const Json& j, const std::string& key, const std::string& where);

}  // namespace tripose
