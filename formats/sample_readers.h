// sample_readers.h — reads the IHDST and INS CSV files of design §9 into core samples, one row at
// a time, checking every field (finite numbers, unit quaternions, positions, strictly increasing
// times, no UTC stream across a leap second). Errors name file:line:column (field).
//
// IHDST file: time, qw, qx, qy, qz (q_is); optional valid (1/0). Or a CCSDS AEM
// (formats/aem_reader.h) whose one inertial frame (ICRF, GCRF, EME2000/J2000) is REF_FRAME_A (or
// REF_FRAME_B) and whose other frame is the tracker.
// INS file: time, lat_deg, lon_deg, alt_m and either roll_deg, pitch_deg, yaw_deg (Z-Y-X) or
// qw, qx, qy, qz (q_n'g, any sign).
#ifndef STARREF_FORMATS_SAMPLE_READERS_H_
#define STARREF_FORMATS_SAMPLE_READERS_H_

#include <fstream>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "core/align.h"
#include "core/input_conventions.h"
#include "core/samples.h"
#include "core/time.h"
#include "core/warnings.h"
#include "formats/aem_reader.h"
#include "formats/csv_reader.h"

namespace starref {

// The columns qw, qx, qy, qz; errors name the missing one.
absl::StatusOr<std::array<int, 4>> QuaternionColumns(const CsvReader& csv);

// The columns of an INS file: position and either Euler angles or a quaternion.
struct InsColumnSet {
  int lat = 0, lon = 0, alt = 0;
  std::optional<std::array<int, 3>> euler;  // roll_deg, pitch_deg, yaw_deg
  std::optional<std::array<int, 4>> q;      // qw, qx, qy, qz
};
absl::StatusOr<InsColumnSet> FindInsColumns(const CsvReader& csv);

// How far from 1 the norm of a quaternion read from a file may be: by the decimals it is printed
// with (QuaternionNormTolerance, core/samples.h), or a fixed tolerance (--quaternion-norm-tolerance).
struct QuaternionNormRule {
  std::optional<double> fixed_tolerance;
  // The tolerance for the current row of `csv`, whose quaternion is in `columns` (w, x, y, z).
  double ToleranceFor(const CsvReader& csv, const std::array<int, 4>& columns) const;
  // The tolerance for components printed with at least `fewest_decimals` decimals.
  double ToleranceForDecimals(int fewest_decimals) const;
  // A refused norm's message with where its tolerance came from and how to set another.
  absl::Status Explain(const absl::Status& refused) const;
};

// The current row of a file as a sample, every field checked; errors name file:line:column.
// The attitude columns are read in `conventions` (input_conventions.h). `as_printed`, when given,
// receives the numbers as the file has them in the API's meaning (what a client sends on).
absl::StatusOr<IhdstSample> IhdstSampleFromRow(const CsvReader& csv, TaiTime t, const std::array<int, 4>& q_columns,
                                               const std::optional<int>& valid_column, const QuaternionNormRule& rule,
                                               std::array<double, 4>* q_is_as_printed = nullptr,
                                               const InputConventions& conventions = {});
absl::StatusOr<InsSample> InsSampleFromRow(const CsvReader& csv, TaiTime t, const InsColumnSet& columns,
                                           const QuaternionNormRule& rule, InsValues* as_printed = nullptr,
                                           const InputConventions& conventions = {});

// Shared by both readers: the time column, its order, and the UTC leap-second rule.
class TimedCsv {
 public:
  static absl::StatusOr<std::unique_ptr<TimedCsv>> Open(const std::string& path, TimeScale scale);
  // Advances; false at the end. On a bad row returns the error through `status`.
  bool Next(absl::Status* status, TaiTime* t, Warnings* warnings);
  CsvReader& csv() { return *csv_; }

 private:
  std::ifstream in_;
  std::optional<CsvReader> csv_;
  TimeScale scale_ = TimeScale::kGps;
  int time_column_ = 0;
  std::optional<TaiTime> last_, first_posix_;
  int last_line_ = 0;
};

class IhdstReader {
 public:
  // A CSV file read in `scale` and `conventions`, or an AEM (IsAemFile), whose epochs carry their
  // own scale and whose quaternions their own convention (the tracker conventions do not apply).
  static absl::StatusOr<IhdstReader> Open(const std::string& path, TimeScale scale, QuaternionNormRule rule = {},
                                          const InputConventions& conventions = {});
  // The next sample, nullopt at the end, or an error naming the row. `q_is_as_printed`, when
  // given, receives q_is [w, x, y, z] as the file prints it (for an AEM whose frames need a
  // rotation, the normalised q_is).
  absl::StatusOr<std::optional<IhdstSample>> Next(Warnings* warnings, std::array<double, 4>* q_is_as_printed = nullptr);
  // Whether the samples carry a valid flag of their own (a CSV `valid` column).
  bool has_valid_column() const { return valid_.has_value(); }
  // "file:line" of the sample last returned.
  std::string Where() const;

 private:
  absl::StatusOr<std::optional<IhdstSample>> NextFromAem(Warnings* warnings, std::array<double, 4>* q_is_as_printed);

  std::unique_ptr<TimedCsv> file_;
  std::unique_ptr<AemReader> aem_;
  int aem_line_ = 0;
  int aem_frames_of_segment_ = 0;                   // the segment the two below were worked out for
  std::optional<Eigen::Quaterniond> q_i_inertial_;  // GCRS axes ← the inertial frame; none: the same axes
  bool tracker_is_frame_b_ = true;
  std::array<int, 4> q_{};
  std::optional<int> valid_;
  QuaternionNormRule rule_;
  InputConventions conventions_;
};

class InsReader {
 public:
  static absl::StatusOr<InsReader> Open(const std::string& path, TimeScale scale, QuaternionNormRule rule = {},
                                        const InputConventions& conventions = {});
  absl::StatusOr<std::optional<InsSample>> Next(Warnings* warnings);
  // Whether the attitude is read from Euler-angle columns (else from a quaternion).
  bool euler() const { return cols_.euler.has_value(); }

 private:
  std::unique_ptr<TimedCsv> file_;
  InsColumnSet cols_;
  QuaternionNormRule rule_;
  InputConventions conventions_;
};

}  // namespace starref

#endif  // STARREF_FORMATS_SAMPLE_READERS_H_
