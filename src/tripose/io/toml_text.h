// Internal to io/: TOML text to a toml11 value with the project's error
// contract (toml11 stays out of the public headers).
#pragma once

#include <string>

#include <toml.hpp>

namespace tripose {

// Checks the text first (invalid UTF-8, on which toml11 overreads inside a
// literal string; NUL bytes), then parses it. Every problem is
// Error("<name>: invalid TOML (line N: ...)").
toml::value ParseTomlText(const std::string& text, const std::string& name);

}  // namespace tripose
