// libFuzzer target: the IERS Earth orientation parsers (14 C04 and finals2000A, and the
// detection between them). A table that parses must answer a lookup anywhere.
#include <cstdint>
#include <string>

#include "core/eop.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  (void)starref::EopTable::ParseC04(text, "fuzz");
  (void)starref::EopTable::ParseFinals2000A(text, "fuzz");
  absl::StatusOr<starref::EopTable> table = starref::EopTable::Parse(text, "fuzz");
  if (table.ok() && !table->rows().empty()) {
    starref::Warnings warnings;
    for (int64_t ns : {int64_t{0}, int64_t{1} << 50, int64_t{1} << 62, -(int64_t{1} << 62)}) {
      (void)table->At(starref::TaiTime{ns}, starref::EopOutsidePolicy::kNearestWithWarning, &warnings);
      (void)table->At(starref::TaiTime{ns}, starref::EopOutsidePolicy::kError, &warnings);
    }
    (void)table->RowsCovering(starref::TaiTime{0}, starref::TaiTime{int64_t{1} << 62});
  }
  return 0;
}
