// warnings.h — a deduplicated list of warnings that reach the user with the results.
//
// Conditions that are not failures but change what a result means (an ERFA "dubious year", a time
// outside the Earth orientation table, UT1−UTC assumed zero) are added here once each and printed
// or returned beside the numbers, never silently dropped.
#ifndef STARREF_CORE_WARNINGS_H_
#define STARREF_CORE_WARNINGS_H_

#include <string>
#include <vector>

#include "absl/container/flat_hash_set.h"

namespace starref {

class Warnings {
 public:
  // Adds `message` unless an identical one was added before. Keeps first-seen order.
  void Add(std::string message);
  const std::vector<std::string>& list() const { return list_; }
  bool empty() const { return list_.empty(); }

 private:
  std::vector<std::string> list_;
  absl::flat_hash_set<std::string> seen_;
};

}  // namespace starref

#endif  // STARREF_CORE_WARNINGS_H_
