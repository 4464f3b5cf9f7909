// aem_reader.h — CCSDS Attitude Ephemeris Messages (504.0-B-2 and its version 1, 504.0-B-1) in
// KVN, read one attitude at a time (design §10, "CCSDS AEM").
//
// A message is a header (CCSDS_AEM_VERS = 1.0 or 2.0 first) and one or more segments, each a
// metadata block (META_START … META_STOP) and a data block (DATA_START … DATA_STOP) of lines
// "EPOCH Q1 Q2 Q3 QC [rates]". Annex F: (Q1, Q2, Q3, QC) rotates REF_FRAME_A into REF_FRAME_B, so
// the Hamilton quaternion (QC, Q1, Q2, Q3) is q_AB, the attitude of B relative to A (C_B^A).
// Version 1 orders the scalar by QUATERNION_TYPE = FIRST|LAST and may give the rotation B to A
// (ATTITUDE_DIR = B2A); version 2 removed both keywords and fixes Q1 Q2 Q3 QC, A to B.
//
// Read as written by other tools: keywords and values in any case, COMMENT lines anywhere, blank
// lines, a UTF-8 byte order mark. Epochs in calendar or day-of-year form on each segment's
// TIME_SYSTEM (UTC with second 60 in a leap second, TAI, GPS, TT); rows outside a segment's
// USEABLE_START_TIME … USEABLE_STOP_TIME are not returned; a row of a later segment at or before
// the last one returned (segments share their boundary epoch) is skipped with a warning.
// Errors name the file, the line and the keyword: "f.aem:12: TIME_SYSTEM = TDB: …".
#ifndef STARREF_FORMATS_AEM_READER_H_
#define STARREF_FORMATS_AEM_READER_H_

#include <array>
#include <fstream>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/time.h"
#include "core/warnings.h"

namespace starref {

// A segment's metadata as it matters for the attitudes.
struct AemSegment {
  int number = 0;                        // 1, 2, … in file order
  std::string ref_frame_a, ref_frame_b;  // upper case, blanks as underscores
  int ref_frame_a_line = 0;
  TimeScale time_scale = TimeScale::kUtc;
  int time_system_line = 0;
  std::string attitude_type;  // upper case
  int values_per_line = 4;    // after the epoch, by attitude_type
  std::optional<TaiTime> useable_start, useable_stop;
  bool scalar_first = false;  // version 1, QUATERNION_TYPE = FIRST
  bool b_to_a = false;        // version 1, ATTITUDE_DIR = B2A
};

// One data line: the epoch and q_AB (B relative to A) as Hamilton [w, x, y, z], as printed (the
// direction already turned to A→B: a B2A quaternion is conjugated, which only flips signs).
struct AemAttitude {
  TaiTime t;
  std::array<double, 4> q_ab_wxyz{};
  int fewest_decimals = 0;  // among the four printed components (the digits rule, design §9)
  int line = 0;
};

// True when the first non-blank line of `path` is "CCSDS_AEM_VERS = …" (any case).
bool IsAemFile(const std::string& path);

class AemReader {
 public:
  // Opens `path` and reads its header and first metadata block.
  static absl::StatusOr<std::unique_ptr<AemReader>> Open(const std::string& path);

  // The next useable attitude, nullopt at the end, or an error naming the file and line.
  absl::StatusOr<std::optional<AemAttitude>> Next(Warnings* warnings);

  // The segment of the attitude last returned (the first one before any).
  const AemSegment& segment() const { return segment_; }
  // "path:line": where the attitude last returned was read.
  std::string Where(int line) const;

 private:
  AemReader() = default;
  bool ReadLine();  // the next line into line_ (trimmed), false at the end
  absl::Status ReadHeader();
  // Reads a metadata block; on entry the line META_START has just been read.
  absl::Status ReadMetadata();
  absl::Status ExpectDataStart();
  absl::Status Error(int line, absl::string_view message) const;

  std::string path_;
  std::ifstream in_;
  std::string raw_;
  absl::string_view line_;
  int line_number_ = 0;
  int version_major_ = 2;
  AemSegment segment_;
  bool in_data_ = false;
  bool at_end_ = false;
  std::optional<TaiTime> last_in_segment_, last_returned_;
  int last_in_segment_line_ = 0;
  int64_t skipped_at_boundary_ = 0;
};

// The time scale of an AEM's epochs (its first segment's TIME_SYSTEM). A scale given explicitly
// for this file (`flag`, e.g. --ihdst-time-scale) that differs is refused: an AEM says its own.
absl::StatusOr<TimeScale> AemFileTimeScale(const std::string& path, std::optional<TimeScale> explicitly_given,
                                           absl::string_view flag);

}  // namespace starref

#endif  // STARREF_FORMATS_AEM_READER_H_
