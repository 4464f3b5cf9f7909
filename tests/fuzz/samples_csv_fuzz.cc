// libFuzzer target: the IHDST (CSV or CCSDS AEM) and INS CSV readers on arbitrary bytes. Every outcome must be a
// sample that passed the readers' checks or a status; never a crash, a hang or a NaN let through.
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "formats/sample_readers.h"

namespace {

std::string ScratchFile() {
  static const std::string path = "/tmp/starref-fuzz-csv-" + std::to_string(::getpid()) + ".csv";
  return path;
}

template <typename Reader>
void ReadAll(const std::string& path, starref::TimeScale scale) {
  absl::StatusOr<Reader> reader = Reader::Open(path, scale);
  if (!reader.ok()) return;
  starref::Warnings warnings;
  for (int i = 0; i < 100000; ++i) {
    auto sample = reader->Next(&warnings);
    if (!sample.ok() || !sample->has_value()) return;
    if (!std::isfinite(static_cast<double>((*sample)->t.ns))) std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = ScratchFile();
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  for (starref::TimeScale scale : {starref::TimeScale::kGps, starref::TimeScale::kUtc}) {
    ReadAll<starref::IhdstReader>(path, scale);
    ReadAll<starref::InsReader>(path, scale);
  }
  return 0;
}
