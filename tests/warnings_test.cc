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

TEST(Warnings, ARepeatedWarningIsListedOnceWithItsCountAndSpan) {
  Warnings w;
  const TaiTime t0{2'000'000'000'000'000'000};
  for (int k = 0; k < 14975; ++k) w.Add("outside the Earth orientation table", TaiTime{t0.ns + k * 40'000'000LL});
  w.Add("no polar motion given");
  w.Add("once", t0);
  EXPECT_THAT(w.list(), ElementsAre("outside the Earth orientation table (14975 times, from "
                                    "2021-05-18T03:32:43.000000000Z to 2021-05-18T03:42:41.960000000Z)",
                                    "no polar motion given", "once (at 2021-05-18T03:32:43.000000000Z)"));
}

TEST(Warnings, MergingTheSameConditionSeenTwiceKeepsTheLargerCountAndTheWiderSpan) {
  Warnings live, final_pass;
  const int64_t t0 = 2'000'000'000'000'000'000;  // 2021-05-18T03:32:43Z
  for (int k = 0; k < 10; ++k) live.Add("late", TaiTime{t0 + k});
  for (int k = 5; k < 30; ++k) final_pass.Add("late", TaiTime{t0 + k});
  final_pass.Add("only in the final pass");
  live.Merge(final_pass);
  ASSERT_EQ(live.size(), 2u);
  EXPECT_THAT(live.list()[0], ::testing::HasSubstr("(25 times, from 2021-05-18T03:32:43.000000000Z to "
                                                   "2021-05-18T03:32:43.000000029Z)"));
  EXPECT_EQ(live.list()[1], "only in the final pass");
}

}  // namespace
}  // namespace starref
