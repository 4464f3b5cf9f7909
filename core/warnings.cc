#include "core/warnings.h"

#include <algorithm>

#include "absl/strings/str_format.h"
#include "core/time.h"

namespace starref {

void Warnings::Count(Entry& e, int64_t times, std::optional<TaiTime> first, std::optional<TaiTime> last) {
  e.count += times;
  Widen(e, first, last);
}

void Warnings::Widen(Entry& e, std::optional<TaiTime> first, std::optional<TaiTime> last) {
  if (first && (!e.first || *first < *e.first)) e.first = first;
  if (last && (!e.last || *last > *e.last)) e.last = last;
}

void Warnings::Add(absl::string_view message, std::optional<TaiTime> at) {
  // The same condition again (once per sample or epoch, often) is caught without hashing.
  if (last_ < entries_.size() && entries_[last_].message == message) {
    Count(entries_[last_], 1, at, at);
    return;
  }
  auto it = seen_.find(message);
  if (it == seen_.end()) {
    it = seen_.emplace(std::string(message), entries_.size()).first;
    entries_.push_back({.message = std::string(message)});
  }
  last_ = it->second;
  Count(entries_[last_], 1, at, at);
}

void Warnings::Merge(const Warnings& other) {
  for (const Entry& e : other.entries_) {
    auto it = seen_.find(e.message);
    if (it == seen_.end()) {
      it = seen_.emplace(e.message, entries_.size()).first;
      entries_.push_back({.message = e.message});
    }
    Entry& mine = entries_[it->second];
    mine.count = std::max(mine.count, e.count);
    Widen(mine, e.first, e.last);
  }
}

std::vector<std::string> Warnings::list() const {
  std::vector<std::string> out;
  out.reserve(entries_.size());
  for (const Entry& e : entries_) {
    if (e.first && e.count == 1) {
      out.push_back(absl::StrFormat("%s (at %s)", e.message, FormatIsoUtc(*e.first)));
    } else if (e.first) {
      out.push_back(absl::StrFormat("%s (%d times, from %s to %s)", e.message, e.count, FormatIsoUtc(*e.first),
                                    FormatIsoUtc(*e.last)));
    } else {
      out.push_back(e.message);
    }
  }
  return out;
}

}  // namespace starref
