#include "core/retry_hint.h"

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"

namespace starref {
namespace {

constexpr absl::string_view kMarker = "; retry in ";

}  // namespace

std::string RetryInSuffix(double seconds) { return absl::StrFormat("%s%.3f s", kMarker, seconds); }

std::optional<double> RetryHintSeconds(absl::string_view message) {
  const size_t at = message.rfind(kMarker);
  if (at == absl::string_view::npos) return std::nullopt;
  absl::string_view rest = message.substr(at + kMarker.size());
  rest = rest.substr(0, rest.find(' '));
  double seconds = 0;
  if (!absl::SimpleAtod(rest, &seconds) || !(seconds >= 0)) return std::nullopt;
  return seconds;
}

}  // namespace starref
