#include "tripose/core/utf8.h"

#include <gtest/gtest.h>

namespace tripose {
namespace {

TEST(Utf8, FindsTheFirstInvalidByte) {
  EXPECT_EQ(FindInvalidUtf8(""), -1);
  EXPECT_EQ(FindInvalidUtf8("plain ascii\n"), -1);
  EXPECT_EQ(FindInvalidUtf8("caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80"), -1);  // 2, 3 and 4 byte forms
  EXPECT_EQ(FindInvalidUtf8("ab\xff"), 2);                                      // never valid
  EXPECT_EQ(FindInvalidUtf8("a\xc3"), 1);                                       // truncated
  EXPECT_EQ(FindInvalidUtf8("\xc0\xaf"), 0);                                    // overlong '/'
  EXPECT_EQ(FindInvalidUtf8("\xe0\x80\xaf"), 0);                                // overlong, 3 bytes
  EXPECT_EQ(FindInvalidUtf8("x\xed\xa0\x80"), 1);                               // surrogate U+D800
  EXPECT_EQ(FindInvalidUtf8("\xf4\x90\x80\x80"), 0);                            // above U+10FFFF
  EXPECT_EQ(FindInvalidUtf8("\xe2\x82"), 0);                                    // cut 3-byte form
  EXPECT_EQ(FindInvalidUtf8("\xe2\x28\xa1"), 0);                                // bad continuation
}

}  // namespace
}  // namespace tripose
