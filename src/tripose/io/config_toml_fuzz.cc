// libFuzzer: a command's --config TOML (ValidateConfigToml) against a fixed
// set of flags of every kind. A file it accepts must hold only known keys.
#include "tripose/core/fuzz_testing.h"
#include "tripose/io/config_toml.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  using K = ConfigKey::Kind;
  static const std::vector<ConfigKey> keys = {
      {"min-confidence", K::kReal, false}, {"threads", K::kInteger, false}, {"seed", K::kUnsigned, false},
      {"quiet", K::kSwitch, false},        {"out", K::kText, false},        {"seqs", K::kText, true},
      {"noise-px", K::kReal, true}};
  fuzz::OnlyTriposeErrors([&] {
    const std::string text = fuzz::AsString(data, size);
    ValidateConfigToml(text, "fuzz.toml", keys, "fuzz");
    NearestName(text.substr(0, 64), {"min-confidence", "threads"});
  });
  return 0;
}
