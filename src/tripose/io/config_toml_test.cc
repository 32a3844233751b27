#include "tripose/io/config_toml.h"

#include <functional>
#include <random>

#include <gtest/gtest.h>

#include "tripose/core/error.h"

namespace tripose {
namespace {

using K = ConfigKey::Kind;

const std::vector<ConfigKey>& Keys() {
  static const std::vector<ConfigKey> keys = {
      {"min-confidence", K::kReal, false}, {"threads", K::kInteger, false}, {"seed", K::kUnsigned, false},
      {"quiet", K::kSwitch, false},        {"out", K::kText, false},        {"seqs", K::kText, true}};
  return keys;
}

std::string ErrorOf(const std::string& text) {
  try {
    ValidateConfigToml(text, "run.toml", Keys(), "`tripose x --help` lists the flags");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ConfigToml, AcceptsTheFlagsWithTheirTypes) {
  EXPECT_EQ(ErrorOf("min-confidence = 0.3\nthreads = 2\nseed = 7\nquiet = true\nout = \"tri\"\n"
                    "seqs = [\"a\", \"b\"]\n"),
            "");
  EXPECT_EQ(ErrorOf("min-confidence = 1\n"), "");  // an integer is a number
  EXPECT_EQ(ErrorOf("seqs = \"a,b\"\n"), "");
  EXPECT_EQ(ErrorOf(""), "");
  EXPECT_EQ(ErrorOf("# only a comment\n"), "");
}

TEST(ConfigToml, AnUnknownKeyNamesTheNearestKnownOne) {
  EXPECT_EQ(ErrorOf("min_confidance = 0.3\n"),
            "run.toml: unknown key 'min_confidance' (did you mean 'min-confidence'?); `tripose x --help` lists the "
            "flags");
  EXPECT_EQ(ErrorOf("thread = 2\n"),
            "run.toml: unknown key 'thread' (did you mean 'threads'?); `tripose x --help` lists the flags");
  EXPECT_EQ(ErrorOf("completely_different = 2\n"),
            "run.toml: unknown key 'completely_different'; `tripose x --help` lists the flags");
  EXPECT_NE(ErrorOf("[calibrate]\nthreads = 2\n").find("[calibrate]: sections are not used"), std::string::npos);
}

TEST(ConfigToml, AValueOfTheWrongTypeIsAnError) {
  EXPECT_EQ(ErrorOf("threads = \"two\"\n"),
            "run.toml: key 'threads' must be a whole number, got a string (`tripose x --help` lists the flags)");
  EXPECT_NE(ErrorOf("threads = 2.5\n").find("must be a whole number, got a real number"), std::string::npos);
  EXPECT_NE(ErrorOf("seed = -1\n").find("must be a whole number >= 0"), std::string::npos);
  EXPECT_NE(ErrorOf("min-confidence = \"high\"\n").find("must be a number, got a string"), std::string::npos);
  EXPECT_NE(ErrorOf("quiet = 1\n").find("must be true or false, got an integer"), std::string::npos);
  EXPECT_NE(ErrorOf("out = [\"a\"]\n").find("must be one value, not a list"), std::string::npos);
  EXPECT_NE(ErrorOf("out = { a = 1 }\n").find("must be a string, got a table"), std::string::npos);
  EXPECT_NE(ErrorOf("seqs = [1.5, true]\n").find("a list of values that are each a string"), std::string::npos);
}

TEST(ConfigToml, NotTomlIsAnError) {
  EXPECT_NE(ErrorOf("threads = = 2\n").find("run.toml: invalid TOML (line 1"), std::string::npos)
      << ErrorOf("threads = = 2\n");
  EXPECT_NE(ErrorOf("just words\n").find("run.toml: invalid TOML"), std::string::npos);
  EXPECT_NE(ErrorOf(std::string("a = \"\xff\xfe\"\n")).find("is not valid UTF-8"), std::string::npos);
  EXPECT_NE(ErrorOf(std::string("a = 1\0", 6)).find("invalid TOML"), std::string::npos);
  // Random bytes: always an error, never silently the defaults.
  std::mt19937 rng(11);
  for (int t = 0; t < 50; ++t) {
    std::string bytes(64, '\0');
    for (char& c : bytes) c = static_cast<char>(rng() & 0xff);
    EXPECT_NE(ErrorOf(bytes), "") << t;
  }
}

TEST(ConfigToml, NearestName) {
  EXPECT_EQ(NearestName("min_confidance", {"min-confidence", "min-views"}), "min-confidence");
  EXPECT_EQ(NearestName("xyz", {"min-confidence", "threads"}), "");
  EXPECT_EQ(NearestName("outt", {"out", "outliers"}), "out");
}

}  // namespace
}  // namespace tripose
