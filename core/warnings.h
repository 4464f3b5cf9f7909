// warnings.h — a deduplicated list of warnings that reach the user with the results.
//
// Conditions that are not failures but change what a result means (an ERFA "dubious year", a time
// outside the Earth orientation table, UT1−UTC assumed zero) are added here once each and printed
// or returned beside the numbers, never silently dropped.
#ifndef STARREF_CORE_WARNINGS_H_
#define STARREF_CORE_WARNINGS_H_

#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/string_view.h"

namespace starref {

class Warnings {
 public:
  // Adds `message` unless an identical one was added before. Keeps first-seen order. A repeat
  // (the common case: a condition holds for every sample) allocates nothing.
  void Add(absl::string_view message);
  const std::vector<std::string>& list() const { return list_; }
  bool empty() const { return list_.empty(); }

 private:
  std::vector<std::string> list_;
  absl::flat_hash_map<std::string, size_t> seen_;  // → its index in list_
  size_t last_ = 0;  // index in list_ of the message added or repeated last
};

}  // namespace starref

#endif  // STARREF_CORE_WARNINGS_H_
