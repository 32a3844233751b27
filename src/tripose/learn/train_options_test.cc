#include "tripose/learn/train_options.h"

#include <set>

#include <gtest/gtest.h>

#include "tripose/core/error.h"

namespace tripose {
namespace {

using Type = TrainOptionField::Type;

// Every field of the table set away from its default, as each type allows.
TrainOptions Changed() {
  TrainOptions o;
  for (const TrainOptionField& f : TrainOptionFields()) {
    if (f.type == Type::kChoice) {
      for (const std::string& c : f.choices)
        if (c != f.get_name(o)) {
          f.set_name(o, c, "test");
          break;
        }
      continue;
    }
    void* m = f.member(o);
    switch (f.type) {
      case Type::kInt:
        *static_cast<int*>(m) += 3;
        break;
      case Type::kInt64:
        *static_cast<int64_t*>(m) += 7;
        break;
      case Type::kUInt64:
        *static_cast<uint64_t*>(m) += 11;
        break;
      case Type::kDouble:
        *static_cast<double*>(m) += 0.125;
        break;
      case Type::kBool:
        *static_cast<bool*>(m) = !*static_cast<bool*>(m);
        break;
      case Type::kString:
        *static_cast<std::string*>(m) += "_x";
        break;
      case Type::kChoice:
        break;
    }
  }
  return o;
}

TEST(TrainOptions, EveryFieldOfTheTableRoundTripsThroughJson) {
  const TrainOptions o = Changed();
  const Json j = o.ToJson();
  const TrainOptions back = TrainOptions::FromJson(j, "test");
  EXPECT_EQ(back.ToJson(), j);
  // And each differs from the default, so nothing was silently dropped.
  const Json d = TrainOptions().ToJson();
  for (const TrainOptionField& f : TrainOptionFields()) {
    Json a = j, b = d;
    std::string key = f.key;
    size_t dot;
    while ((dot = key.find('.')) != std::string::npos) {
      a = a.at(key.substr(0, dot));
      b = b.at(key.substr(0, dot));
      key = key.substr(dot + 1);
    }
    EXPECT_NE(a.at(key), b.at(key)) << f.key;
  }
}

TEST(TrainOptions, TableKeysAndFlagsAreUniqueAndMembersDistinct) {
  std::set<std::string> keys, flags;
  std::set<void*> members;
  TrainOptions o;
  for (const TrainOptionField& f : TrainOptionFields()) {
    EXPECT_TRUE(keys.insert(f.key).second) << f.key;
    if (!f.flag.empty()) {
      EXPECT_TRUE(flags.insert(f.flag).second) << f.flag;
      EXPECT_FALSE(f.help.empty()) << f.flag;
    }
    if (f.type != Type::kChoice) {
      EXPECT_TRUE(members.insert(f.member(o)).second) << f.key;
    }
  }
  EXPECT_GE(keys.size(), 30u);
}

TEST(TrainOptions, RequiredKeysAndTypesAreChecked) {
  Json j = TrainOptions().ToJson();
  j["model"].erase("window");
  EXPECT_THROW(TrainOptions::FromJson(j, "test"), Error);
  j = TrainOptions().ToJson();
  j["lr"] = "fast";
  EXPECT_THROW(TrainOptions::FromJson(j, "test"), Error);
  j = TrainOptions().ToJson();
  j["mode"] = "bogus";
  EXPECT_THROW(TrainOptions::FromJson(j, "test"), Error);
  // Optional keys take their defaults.
  j = TrainOptions().ToJson();
  j.erase("epochs");
  j.erase("weights");
  const TrainOptions o = TrainOptions::FromJson(j, "test");
  EXPECT_EQ(o.epochs, TrainOptions().epochs);
  EXPECT_EQ(o.weights.reproj, TrainOptions().weights.reproj);
}

TEST(TrainOptions, ResumeMismatchNamesTheFirstInvariantOptionThatChanged) {
  TrainOptions a;
  const Json was = a.ToJson();
  EXPECT_EQ(ResumeMismatch(was, a), "");
  TrainOptions b = a;
  b.epochs = 99;  // may change on resume
  b.threads = 1;
  EXPECT_EQ(ResumeMismatch(was, b), "");
  b.model.window = 9;
  EXPECT_EQ(ResumeMismatch(was, b), "was trained with model.window = 27, now 9");
  TrainOptions c = a;
  c.weights.reproj = 2.0;
  EXPECT_NE(ResumeMismatch(was, c).find("weights.reproj"), std::string::npos);
}

}  // namespace
}  // namespace tripose
