#include "core/checks.h"

#include <cmath>

#include "absl/strings/str_format.h"

namespace starref {

namespace {

// The length of the well-formed UTF-8 sequence at the start of `s` (RFC 3629), or 0.
size_t Utf8SequenceLength(absl::string_view s) {
  const auto byte = [&](size_t i) { return static_cast<unsigned char>(s[i]); };
  const auto continuation = [&](size_t i) { return i < s.size() && (byte(i) & 0xC0) == 0x80; };
  const unsigned char b = byte(0);
  if (b < 0x80) return 1;
  if (b >= 0xC2 && b <= 0xDF) return continuation(1) ? 2 : 0;
  if (b >= 0xE0 && b <= 0xEF) {
    if (!continuation(1) || !continuation(2)) return 0;
    if (b == 0xE0 && byte(1) < 0xA0) return 0;   // overlong
    if (b == 0xED && byte(1) >= 0xA0) return 0;  // a surrogate
    return 3;
  }
  if (b >= 0xF0 && b <= 0xF4) {
    if (!continuation(1) || !continuation(2) || !continuation(3)) return 0;
    if (b == 0xF0 && byte(1) < 0x90) return 0;  // overlong
    if (b == 0xF4 && byte(1) >= 0x90) return 0;  // past U+10FFFF
    return 4;
  }
  return 0;
}

}  // namespace

std::string Excerpt(absl::string_view value) {
  constexpr size_t kMostShown = 80;
  std::string out;
  size_t i = 0;
  while (i < value.size() && i < kMostShown) {
    const unsigned char b = static_cast<unsigned char>(value[i]);
    const size_t n = Utf8SequenceLength(value.substr(i));
    if (n == 0 || b < 0x20 || b == 0x7F) {
      absl::StrAppendFormat(&out, "\\x%02X", b);
      ++i;
    } else {
      out.append(value.data() + i, n);
      i += n;
    }
  }
  if (i >= value.size()) return out;
  return absl::StrFormat("%s… (%d bytes)", out, value.size());
}

absl::Status CheckFinite(double value, absl::string_view field) {
  if (std::isfinite(value)) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrFormat("%s = %g; must be a finite number", field, value));
}

absl::Status CheckInRange(double value, double lo, double hi, absl::string_view field) {
  if (!std::isfinite(value)) return CheckFinite(value, field);
  if (value >= lo && value <= hi) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrFormat("%s = %.10g; must be within [%g, %g]", field, value, lo, hi));
}

absl::Status CheckInHalfOpenRange(double value, double lo, double hi, absl::string_view field) {
  if (!std::isfinite(value)) return CheckFinite(value, field);
  if (value >= lo && value < hi) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrFormat("%s = %.10g; must be within [%g, %g)", field, value, lo, hi));
}

}  // namespace starref
