#include "core/warnings.h"

namespace starref {

void Warnings::Add(absl::string_view message) {
  // The same condition again (once per sample or epoch, often) is caught without hashing.
  if (last_ < list_.size() && list_[last_] == message) return;
  auto it = seen_.find(message);
  if (it == seen_.end()) {
    it = seen_.emplace(std::string(message), list_.size()).first;
    list_.emplace_back(message);
  }
  last_ = it->second;
}

}  // namespace starref
