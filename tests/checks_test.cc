// Excerpt: what a client sent, shown in a message, can break neither a log line nor a JSON or
// gRPC message, and a long value is cut.
#include "core/checks.h"

#include <string>

#include "gtest/gtest.h"

namespace starref {
namespace {

TEST(Excerpt, KeepsPrintableUtf8AsItIs) {
  EXPECT_EQ(Excerpt("session s0001"), "session s0001");
  EXPECT_EQ(Excerpt("47.3\xC2\xB0 N, \xE2\x80\x9Cq\xE2\x80\x9D, \xF0\x9F\x9B\xB0"), "47.3° N, “q”, 🛰");
}

TEST(Excerpt, ShowsControlBytesAndBytesThatAreNotUtf8AsHex) {
  EXPECT_EQ(Excerpt("/v1/x\r\nSet-Cookie: a"), "/v1/x\\x0D\\x0ASet-Cookie: a");
  EXPECT_EQ(Excerpt(std::string("a\0b\x7f", 4)), "a\\x00b\\x7F");
  EXPECT_EQ(Excerpt("\xFF\xFE"), "\\xFF\\xFE");
  // A lead byte without its continuation, an overlong '/', a UTF-16 surrogate, past U+10FFFF.
  EXPECT_EQ(Excerpt("\xC3("), "\\xC3(");
  EXPECT_EQ(Excerpt("\xC0\xAF"), "\\xC0\\xAF");
  EXPECT_EQ(Excerpt("\xED\xA0\x80"), "\\xED\\xA0\\x80");
  EXPECT_EQ(Excerpt("\xF4\x90\x80\x80"), "\\xF4\\x90\\x80\\x80");
}

TEST(Excerpt, CutsALongValueAfter80BytesAndGivesItsLength) {
  EXPECT_EQ(Excerpt(std::string(80, 'x')), std::string(80, 'x'));
  EXPECT_EQ(Excerpt(std::string(200000, 'x')), std::string(80, 'x') + "… (200000 bytes)");
  // Never in the middle of a character: the 80th byte starts a two-byte one, which is kept whole.
  const std::string text = std::string(79, 'a') + "\xC2\xB0" + "tail";
  EXPECT_EQ(Excerpt(text), std::string(79, 'a') + "°… (85 bytes)");
}

}  // namespace
}  // namespace starref
