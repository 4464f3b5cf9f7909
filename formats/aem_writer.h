// aem_writer.h — writes a CCSDS Attitude Ephemeris Message, version 2.0 in KVN (504.0-B-2): one
// segment of quaternions (Q1 Q2 Q3 QC, REF_FRAME_A to REF_FRAME_B, QC ≥ 0), epochs in calendar
// form with nanoseconds on the segment's TIME_SYSTEM (second 60 in a UTC leap second), numbers
// fixed-point with 15 decimals (16 digits, within the standard's limit; 1e-15 of resolution).
#ifndef STARREF_FORMATS_AEM_WRITER_H_
#define STARREF_FORMATS_AEM_WRITER_H_

#include <ostream>
#include <span>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "core/time.h"

namespace starref {

struct AemSegmentToWrite {
  std::string object_name = "UNKNOWN";
  std::string object_id = "UNKNOWN";
  std::string center_name = "EARTH";
  std::string ref_frame_a, ref_frame_b;
  TimeScale time_scale = TimeScale::kGps;
  std::vector<std::string> header_comments, metadata_comments;
  TaiTime created;  // CREATION_DATE, written in UTC
};

// An attitude to write: q_ab is B relative to A (C_B^A), any sign.
struct TimedAttitude {
  TaiTime t;
  Eigen::Quaterniond q_ab;
};

// Writes the message; `attitudes` in strictly increasing time, at least one.
void WriteAem(std::ostream& out, const AemSegmentToWrite& segment, std::span<const TimedAttitude> attitudes);

}  // namespace starref

#endif  // STARREF_FORMATS_AEM_WRITER_H_
