// libFuzzer target: a decoded sample batch handed to a live session (what StreamSamples does
// with each message). The input is a serialised SampleBatch (and, shifted by a byte, another one).
// A batch is either taken whole or refused with the session unchanged.
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>

#include "server/commit_queue.h"
#include "server/memory_store.h"
#include "server/session_registry.h"

namespace {

struct World {
  starref::MemorySessionStore store;
  starref::CommitQueue queue{&store};
  starref::SessionRegistry registry{&queue, 1000000, nullptr};
};

World& TheWorld() {
  static World* world = new World();  // lives for the whole run
  return *world;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  World& w = TheWorld();
  starref::v1::SessionConfig config;
  config.set_time_scale(size > 0 && (data[0] & 1) ? starref::v1::TIME_SCALE_UTC : starref::v1::TIME_SCALE_GPS);
  config.mutable_earth_orientation()->set_dut1_s(0.1);
  config.set_estimate_every_batches(1);
  absl::StatusOr<std::shared_ptr<starref::FlightSession>> session = w.registry.Create(config);
  if (!session.ok()) std::abort();
  // Two batches from the same bytes (the second shifted by one) into one session.
  for (size_t offset : {size_t{0}, size_t{1}}) {
    if (offset > size) break;
    starref::v1::SampleBatch batch;
    if (!batch.ParseFromArray(data + offset, static_cast<int>(size - offset))) continue;
    const starref::v1::Session before = (*session)->Describe();
    const absl::Status submitted =
        (*session)->Submit(offset ? "b" : "", 0, batch, true, [](absl::StatusOr<starref::BatchOutcome>) {});
    w.queue.Flush();
    if (!submitted.ok()) {
      const starref::v1::Session after = (*session)->Describe();
      if (after.SerializeAsString() != before.SerializeAsString()) std::abort();  // a refusal changed it
    }
  }
  (void)(*session)->Latest();
  (void)w.registry.Delete((*session)->id());
  return 0;
}
