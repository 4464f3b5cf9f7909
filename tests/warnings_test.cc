// Tests of core/warnings: each message once, in the order first seen, however the repeats
// interleave (a repeat of the last message is caught before the hash set).
#include "core/warnings.h"

#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace starref {
namespace {

using ::testing::ElementsAre;

TEST(Warnings, KeepsEachMessageOnceInFirstSeenOrder) {
  Warnings w;
  EXPECT_TRUE(w.empty());
  for (const char* m : {"a", "b", "a", "a", "b", "c", "a", "c", "c", "b"}) w.Add(m);
  EXPECT_THAT(w.list(), ElementsAre("a", "b", "c"));
}

TEST(Warnings, ComparesTextNotAddresses) {
  Warnings w;
  std::string buffer = "UT1-UTC = 0 assumed";
  w.Add(buffer);
  buffer = "xp = yp = 0 assumed";  // the same storage, another message
  w.Add(buffer);
  w.Add(std::string("UT1-UTC = 0 assumed"));
  EXPECT_THAT(w.list(), ElementsAre("UT1-UTC = 0 assumed", "xp = yp = 0 assumed"));
}

TEST(Warnings, ACopyDeduplicatesOnItsOwn) {
  Warnings w;
  w.Add("a");
  w.Add("b");
  Warnings copy = w;
  w = Warnings();  // the original goes
  copy.Add("b");
  copy.Add("a");
  copy.Add("d");
  EXPECT_THAT(copy.list(), ElementsAre("a", "b", "d"));
  EXPECT_TRUE(w.empty());
}

}  // namespace
}  // namespace starref
