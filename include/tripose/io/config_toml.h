// Checks a command's --config TOML file before the flag parser reads it.
//
// The file must be valid UTF-8 TOML with top-level keys only. Every key must
// be one of the command's flags (an unknown key is an error that names the
// nearest known key: `min_confidance` -> `min-confidence`) and every value
// must have the flag's type. Without this check a typo, a value of the wrong
// type or a file of random bytes would run silently with the defaults.
#pragma once

#include <string>
#include <vector>

namespace tripose {

struct ConfigKey {
  enum class Kind {
    kSwitch,    // true / false
    kInteger,   // a whole number
    kUnsigned,  // a whole number >= 0
    kReal,      // an integer or a real number
    kText,      // a string (a number is taken as written)
  };
  std::string name;  // the long flag name without "--"
  Kind kind = Kind::kText;
  bool list = false;  // the flag takes several values (a TOML list is allowed)
};

// Throws Error("<name>: ...") naming the key and what was expected; `hint`
// ends the message (say "`tripose calibrate --help` lists the flags").
void ValidateConfigToml(const std::string& text, const std::string& name, const std::vector<ConfigKey>& keys,
                        const std::string& hint);

// The nearest of `candidates` to `key` by edit distance (ignoring the
// difference between '_' and '-'), or "" when none is close.
std::string NearestName(const std::string& key, const std::vector<std::string>& candidates);

}  // namespace tripose
