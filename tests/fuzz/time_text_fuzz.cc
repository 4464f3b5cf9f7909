// libFuzzer target: the time parsers (ISO 8601 UTC, with 23:59:60; decimal seconds of every
// scale; calendar and day-of-year epochs of every scale). A parsed time must convert back
// without a crash, and a calendar epoch must read back from its own formatting.
#include <cstdint>
#include <string>

#include "core/time.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  starref::Warnings warnings;
  (void)starref::ParseIsoUtc(text, &warnings);
  (void)starref::ParseDecimalSeconds(text);
  for (starref::TimeScale scale :
       {starref::TimeScale::kGps, starref::TimeScale::kTai, starref::TimeScale::kUtc, starref::TimeScale::kTt}) {
    absl::StatusOr<starref::TaiTime> t = starref::ParseTimeText(scale, text, &warnings);
    if (t.ok()) (void)starref::FromTai(scale, *t, &warnings);
    absl::StatusOr<starref::TaiTime> c = starref::ParseCalendarTime(scale, text, &warnings);
    if (c.ok()) {
      absl::StatusOr<starref::TaiTime> again =
          starref::ParseCalendarTime(scale, starref::FormatCalendarTime(scale, *c), &warnings);
      if (!again.ok() || *again != *c) __builtin_trap();
    }
  }
  return 0;
}
