#include "core/warnings.h"

#include <utility>

namespace starref {

void Warnings::Add(std::string message) {
  if (seen_.insert(message).second) list_.push_back(std::move(message));
}

}  // namespace starref
