// warnings.h — a deduplicated list of warnings that reach the user with the results.
//
// Conditions that are not failures but change what a result means (an ERFA "dubious year", a time
// outside the Earth orientation table, UT1−UTC assumed zero) are added here and printed or
// returned beside the numbers, never silently dropped. A condition that holds for many samples
// is listed once, with how often it was met and the first and last instants it concerned.
#ifndef STARREF_CORE_WARNINGS_H_
#define STARREF_CORE_WARNINGS_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/string_view.h"
#include "core/instant.h"

namespace starref {

class Warnings {
 public:
  // Adds `message`, or counts it again if it was added before (first-seen order is kept). `at`:
  // the instant it concerns, if any. A repeat (the common case: a condition holds for every
  // sample) allocates nothing.
  void Add(absl::string_view message, std::optional<TaiTime> at = std::nullopt);
  // Every warning of `other`, with its count and instants. One that both hold (the same
  // condition seen by two passes over the same samples) keeps the larger count and the wider span.
  void Merge(const Warnings& other);
  // One line a distinct warning: the message, then "(at T)" or "(N times, from T1 to T2)" where
  // it concerned instants (ISO 8601 UTC).
  std::vector<std::string> list() const;
  bool empty() const { return entries_.empty(); }
  size_t size() const { return entries_.size(); }

 private:
  struct Entry {
    std::string message;
    int64_t count = 0;
    std::optional<TaiTime> first, last;
  };
  static void Count(Entry& e, int64_t times, std::optional<TaiTime> first, std::optional<TaiTime> last);
  static void Widen(Entry& e, std::optional<TaiTime> first, std::optional<TaiTime> last);
  std::vector<Entry> entries_;
  absl::flat_hash_map<std::string, size_t> seen_;  // → its index in entries_
  size_t last_ = 0;                                // index in entries_ of the message added or repeated last
};

}  // namespace starref

#endif  // STARREF_CORE_WARNINGS_H_
