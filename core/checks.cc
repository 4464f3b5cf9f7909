#include "core/checks.h"

#include <cmath>

#include "absl/strings/str_format.h"

namespace starref {

std::string Excerpt(absl::string_view value) {
  constexpr size_t kMostShown = 80;
  if (value.size() <= kMostShown) return std::string(value);
  return absl::StrFormat("%s… (%d characters)", value.substr(0, kMostShown), value.size());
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
