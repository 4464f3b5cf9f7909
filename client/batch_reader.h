// batch_reader.h — reads an IHDST file (CSV or CCSDS AEM) and an INS CSV file (design §9) into
// the service's sample batches, merged in time order and numbered from 1. Values go out as written in the files
// (degrees, raw quaternions), so the server computes exactly what `starref estimate` computes.
#ifndef STARREF_CLIENT_BATCH_READER_H_
#define STARREF_CLIENT_BATCH_READER_H_

#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "formats/sample_readers.h"
#include "starref/v1/starref.pb.h"

namespace starref {

class BatchReader {
 public:
  // A batch closes at `max_samples` samples or when it spans more than `max_span_s` seconds.
  static absl::StatusOr<std::unique_ptr<BatchReader>> Open(const std::string& ihdst_path, const std::string& ins_path,
                                                           TimeScale scale, TimeScale ins_scale, size_t max_samples,
                                                           double max_span_s, QuaternionNormRule rule = {},
                                                           const InputConventions& conventions = {});
  // The next batch, nullopt at the end; errors name file:line:column.
  absl::StatusOr<std::optional<v1::SampleBatch>> Next(Warnings* warnings);
  // The time of the first sample of the batch last returned.
  TaiTime batch_start() const { return batch_start_; }

 private:
  struct Row {
    TaiTime t;
    bool is_ins;
  };
  absl::Status Fill(bool ins, Warnings* warnings);  // reads the next row of one file, if any
  absl::Status AppendIhdst(v1::IhdstColumns* out);
  absl::Status AppendIns(v1::InsColumns* out);

  std::optional<IhdstReader> ihdst_;
  std::optional<IhdstSample> next_ihdst_sample_;
  std::array<double, 4> next_ihdst_printed_{};
  std::unique_ptr<TimedCsv> ins_;
  TimeScale scale_ = TimeScale::kGps;
  size_t max_samples_ = 0;
  QuaternionNormRule rule_;
  InputConventions conventions_;
  int64_t max_span_ns_ = 0;
  uint64_t sequence_ = 0;
  std::optional<TaiTime> next_ihdst_, next_ins_;
  InsColumnSet ins_cols_;
  TaiTime batch_start_;
};

// The first and last time of a CSV file's time column, or of an AEM's useable epochs (for the
// Earth orientation rows a session needs), reading the whole file.
absl::StatusOr<std::pair<TaiTime, TaiTime>> TimeSpan(const std::string& path, TimeScale scale);

}  // namespace starref

#endif  // STARREF_CLIENT_BATCH_READER_H_
