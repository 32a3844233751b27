// UTF-8 validation for text formats that require it (TOML). Debian's toml11
// reads out of bounds on invalid UTF-8 inside a literal string (found by
// fuzzing, docs/robustness.md), so TOML text is checked before it is parsed.
#pragma once

#include <cstdint>
#include <string>

namespace tripose {

// Offset of the first byte that does not start or continue a well-formed
// UTF-8 sequence (overlong forms, surrogates and code points above U+10FFFF
// are ill-formed), or -1 when the whole text is valid.
int64_t FindInvalidUtf8(const std::string& text);

}  // namespace tripose
