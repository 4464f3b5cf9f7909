#include "server/memory_store.h"

#include <pthread.h>
#include <sys/mman.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <deque>

#include "absl/strings/str_format.h"
#include "core/status_macros.h"

namespace starref {
namespace {

constexpr size_t kFirstBlock = size_t{64} << 10, kPage = 4096;
constexpr size_t kHugePage = size_t{2} << 20;
constexpr size_t kReadyBlocks = 4;  // 8 MiB: a 100-sample batch a second for an hour is 22 MiB

}  // namespace

MemorySessionStore::Block::Block(size_t bytes, bool populate) {
  // Mapped on the commit path: ordinary pages, faulted in as batches fill them. (A huge page
  // would be zeroed whole, 2 MiB at once, by the commit that first touches it.)
  if (!populate) {
    bytes = (bytes + kPage - 1) / kPage * kPage;
    void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) return;
    data = static_cast<char*>(p);
    size = bytes;
    return;
  }
  // Made ahead of need: on 2 MiB boundaries, as transparent huge pages where the kernel allows them
  // ("madvise" mode): one page-table entry per 2 MiB instead of 512, which matters most where
  // the hypervisor shadows page tables.
  bytes = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* p = mmap(nullptr, bytes + kHugePage, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) return;
  const uintptr_t start = reinterpret_cast<uintptr_t>(p);
  const uintptr_t aligned = (start + kHugePage - 1) / kHugePage * kHugePage;
  if (aligned > start) munmap(p, aligned - start);
  if (const uintptr_t end = start + bytes + kHugePage; end > aligned + bytes) {
    munmap(reinterpret_cast<void*>(aligned + bytes), end - aligned - bytes);
  }
  data = reinterpret_cast<char*>(aligned);
  size = bytes;
  (void)madvise(data, size, MADV_HUGEPAGE);  // advice: without it, ordinary pages
  // Faulted in now, in one call, rather than page by page as batches arrive (Linux 5.14).
#ifdef MADV_POPULATE_WRITE
  (void)madvise(data, size, MADV_POPULATE_WRITE);
#endif
}

MemorySessionStore::Block::~Block() {
  if (data != nullptr) munmap(data, size);
}

MemorySessionStore::MemorySessionStore() {
  provisioner_ = std::thread([this] {
    pthread_setname_np(pthread_self(), "store-blocks");
    ProvisionLoop();
  });
}

MemorySessionStore::~MemorySessionStore() {
  {
    std::lock_guard<std::mutex> lock(ready_mu_);
    stopping_ = true;
  }
  wake_provisioner_.notify_one();
  provisioner_.join();
}

void MemorySessionStore::ProvisionLoop() {
  std::unique_lock<std::mutex> lock(ready_mu_);
  while (true) {
    wake_provisioner_.wait(
        lock, [&] { return stopping_ || (wanted_ && !provision_failed_ && ready_.size() < kReadyBlocks / 2); });
    if (stopping_) return;
    while (ready_.size() < kReadyBlocks && !stopping_) {
      lock.unlock();
      auto block = std::make_shared<Block>(kHugePage, /*populate=*/true);
      lock.lock();
      if (block->data == nullptr) {
        // Out of memory: commits map (and fail) themselves; tried again at the next block taken.
        provision_failed_ = true;
        break;
      }
      ready_.push_back(std::move(block));
    }
  }
}

std::shared_ptr<MemorySessionStore::Block> MemorySessionStore::TakeReadyBlock() {
  std::shared_ptr<Block> block;
  bool low = false;
  {
    std::lock_guard<std::mutex> lock(ready_mu_);
    wanted_ = true;
    if (!ready_.empty()) {
      block = std::move(ready_.back());
      ready_.pop_back();
    }
    low = ready_.size() < kReadyBlocks / 2;
    if (low) provision_failed_ = false;
  }
  if (low) wake_provisioner_.notify_one();
  return block;
}

absl::StatusOr<absl::string_view> MemorySessionStore::Keep(Entry& e, absl::string_view bytes) {
  if (e.blocks.empty() || e.blocks.back()->size - e.blocks.back()->used < bytes.size()) {
    const size_t doubled = e.blocks.empty() ? kFirstBlock : std::min(2 * e.blocks.back()->size, kHugePage);
    const size_t size = std::max(doubled, (bytes.size() + kPage - 1) / kPage * kPage);
    std::shared_ptr<Block> block = size == kHugePage ? TakeReadyBlock() : nullptr;
    if (block == nullptr) block = std::make_shared<Block>(size, /*populate=*/false);
    if (block->data == nullptr) {
      return absl::ResourceExhaustedError(absl::StrFormat(
          "session %s: no memory for a batch of %d bytes (a block of %d)", e.session.session_id, bytes.size(), size));
    }
    e.blocks.push_back(std::move(block));
  }
  Block& b = *e.blocks.back();
  char* at = b.data + b.used;
  if (!bytes.empty()) std::memcpy(at, bytes.data(), bytes.size());
  b.used += bytes.size();
  return absl::string_view(at, bytes.size());
}

absl::Status MemorySessionStore::Commit(absl::Span<const StoreWrite> writes) {
  std::lock_guard<std::mutex> lock(mu_);
  // Check every write against the state the earlier ones leave, then apply: all or none.
  std::map<std::string, bool> exists;  // overlay of creations and deletions in this transaction
  std::map<std::tuple<absl::string_view, absl::string_view, uint64_t>, absl::string_view> added;  // → payload
  std::vector<bool> skip(writes.size(), false);  // the same batch again: already stored
  const auto present = [&](const std::string& id) {
    auto it = exists.find(id);
    return it != exists.end() ? it->second : sessions_.count(id) > 0;
  };
  for (size_t i = 0; i < writes.size(); ++i) {
    const StoreWrite& w = writes[i];
    switch (w.kind) {
      case StoreWrite::Kind::kNone:
      case StoreWrite::Kind::kReleaseLease: break;
      case StoreWrite::Kind::kCreateSession:
        if (present(w.session_id)) return absl::AlreadyExistsError(absl::StrFormat("session %s exists", w.session_id));
        exists[w.session_id] = true;
        break;
      case StoreWrite::Kind::kAppendBatch: {
        if (!present(w.session_id))
          return absl::NotFoundError(absl::StrFormat("session %s is not stored", w.session_id));
        std::optional<absl::string_view> held;
        if (auto it = sessions_.find(w.session_id); it != sessions_.end() && exists.count(w.session_id) == 0) {
          if (auto k = it->second.keys.find({w.stream_id, w.sequence}); k != it->second.keys.end()) {
            held = it->second.batches[k->second].payload;
          }
        }
        if (auto a = added.find({w.session_id, w.stream_id, w.sequence}); a != added.end()) held = a->second;
        if (held && *held == w.bytes) {
          skip[i] = true;
          break;
        }
        if (held) {
          return absl::AlreadyExistsError(absl::StrFormat("session %s holds another batch %d of stream \"%s\"",
                                                          w.session_id, w.sequence, w.stream_id));
        }
        added[{w.session_id, w.stream_id, w.sequence}] = w.bytes;
        break;
      }
      case StoreWrite::Kind::kSaveSnapshot:
      case StoreWrite::Kind::kSaveSummary:
      case StoreWrite::Kind::kDeleteSession:
        if (!present(w.session_id))
          return absl::NotFoundError(absl::StrFormat("session %s is not stored", w.session_id));
        if (w.kind == StoreWrite::Kind::kDeleteSession) exists[w.session_id] = false;
        break;
    }
  }
  // The payloads are copied before anything changes, so that running out of memory changes
  // nothing: a session created in this transaction gets a new entry, moved in when it is created.
  std::deque<Entry> created;
  std::vector<Entry*> created_at(writes.size(), nullptr);
  std::vector<absl::string_view> kept(writes.size());
  std::map<absl::string_view, Entry*> target;  // sessions created or deleted (nullptr) so far
  for (size_t i = 0; i < writes.size(); ++i) {
    const StoreWrite& w = writes[i];
    if (w.kind == StoreWrite::Kind::kCreateSession) {
      Entry& e = created.emplace_back();
      e.session.session_id = w.session_id;
      e.session.config = w.bytes;
      target[w.session_id] = created_at[i] = &e;
    } else if (w.kind == StoreWrite::Kind::kDeleteSession) {
      target[w.session_id] = nullptr;
    } else if (w.kind == StoreWrite::Kind::kAppendBatch && !skip[i]) {
      auto t = target.find(w.session_id);
      Entry& e = t != target.end() ? *t->second : sessions_.at(w.session_id);  // present: checked above
      ASSIGN_OR_RETURN(kept[i], Keep(e, w.bytes));
    }
  }
  for (size_t i = 0; i < writes.size(); ++i) {
    const StoreWrite& w = writes[i];
    if (skip[i]) continue;
    switch (w.kind) {
      case StoreWrite::Kind::kNone:
      case StoreWrite::Kind::kReleaseLease: break;
      case StoreWrite::Kind::kCreateSession: sessions_[w.session_id] = std::move(*created_at[i]); break;
      case StoreWrite::Kind::kAppendBatch: {
        Entry& e = sessions_[w.session_id];
        e.keys[{w.stream_id, w.sequence}] = e.batches.size();
        e.batches.push_back({.stream_id = w.stream_id, .sequence = w.sequence, .payload = kept[i]});
        break;
      }
      case StoreWrite::Kind::kSaveSnapshot: sessions_[w.session_id].session.snapshot = w.bytes; break;
      case StoreWrite::Kind::kSaveSummary: sessions_[w.session_id].session.summary = w.bytes; break;
      case StoreWrite::Kind::kDeleteSession: sessions_.erase(w.session_id); break;
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<StoredSession>> MemorySessionStore::LoadSessions() {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<StoredSession> out;
  for (const auto& [id, e] : sessions_) out.push_back(e.session);
  return out;
}

absl::Status MemorySessionStore::ReadBatches(const std::string& session_id,
                                             const std::function<absl::Status(const StoredBatch&)>& visit) {
  // visit runs without the lock; the blocks stay mapped until it is done, even if the session is
  // deleted meanwhile.
  std::vector<HeldBatch> batches;
  std::vector<std::shared_ptr<Block>> blocks;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = sessions_.find(session_id);
    if (it == sessions_.end()) return absl::OkStatus();
    batches = it->second.batches;
    blocks = it->second.blocks;
  }
  StoredBatch b;
  for (const HeldBatch& h : batches) {
    b.stream_id = h.stream_id;
    b.sequence = h.sequence;
    b.payload.assign(h.payload.data(), h.payload.size());
    if (absl::Status s = visit(b); !s.ok()) return s;
  }
  return absl::OkStatus();
}

}  // namespace starref
