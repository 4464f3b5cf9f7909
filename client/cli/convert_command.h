// convert_command.h — `starref convert` (design §9): inertial → NED conversion of a CSV file or
// of a CCSDS AEM at a fixed site.
//
// Input columns: time, lat_deg, lon_deg, alt_m; optionally qw, qx, qy, qz (q_is) and per-row
// dut1_s, xp_arcsec, yp_arcsec (override the table and the constants for that row).
// Output: the input columns, then ni_qw..ni_qz (q_ni, w ≥ 0) and, where q_is was given,
// ns_qw..ns_qz (w ≥ 0) and roll_deg, pitch_deg, yaw_deg of q_ns.
// With an aberration correction selected, q_ns uses the corrected q_is and a last column,
// aberration_arcsec, gives the size of the correction; the vehicle term reads the velocity over
// the ground from vel_n_mps, vel_e_mps, vel_d_mps.
#ifndef STARREF_CLIENT_CLI_CONVERT_COMMAND_H_
#define STARREF_CLIENT_CLI_CONVERT_COMMAND_H_

#include <functional>
#include <istream>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "Eigen/Geometry"

#include "absl/status/status.h"
#include "core/eop.h"
#include "core/frames.h"
#include "core/time.h"
#include "core/warnings.h"
#include "formats/sample_readers.h"

namespace starref {

// A row for a server to convert, and what it returns (q_ni and, where q_is was given, q_ns).
struct RemoteRow {
  int64_t time_ns;
  double lat_deg, lon_deg, alt_m;
  std::optional<Eigen::Quaterniond> q_is;  // as given (ComponentsForUnitNormCheck, core/samples.h)
};
struct RemoteConversion {
  std::vector<Eigen::Quaterniond> q_ni, q_ns;
  std::vector<std::string> warnings;
};
// Converts `n` rows (the i-th from `row(i)`) remotely.
using RemoteConverterFn =
    std::function<absl::StatusOr<RemoteConversion>(size_t n, const std::function<RemoteRow(size_t)>& row)>;

// A fixed site for attitudes that come without positions (a ground test): degrees and metres.
struct FixedPosition {
  double lat_deg = 0, lon_deg = 0, alt_m = 0;
};

struct ConvertOptions {
  TimeScale time_scale = TimeScale::kGps;
  FrameModel frame_model = FrameModel::kIau2006;
  const EopTable* eop_table = nullptr;  // may be null
  EopConstants eop_constants;
  EopOutsidePolicy eop_outside = EopOutsidePolicy::kNearestWithWarning;
  AberrationTerms aberration;
  QuaternionNormRule quaternion_norm;
  InputConventions conventions;           // the tracker's (--ihdst-quaternion-frame, -order)
  RemoteConverterFn remote;               // set: convert on a server (convert --server)
  std::optional<FixedPosition> position;  // --position: the site of every row of an AEM
};

// Converts every row of `in` (named `in_name` in messages) to `out`. Stops at the first bad row
// with a status naming file, line, column and value. Warnings go to `warnings`.
absl::Status RunConvert(const ConvertOptions& options, std::istream& in, const std::string& in_name, std::ostream& out,
                        Warnings* warnings);

// The same for a CCSDS AEM of tracker attitudes (formats/aem_reader.h) at the fixed site
// `options.position`: the output's input columns are time (in the AEM's TIME_SYSTEM), lat_deg,
// lon_deg, alt_m and qw, qx, qy, qz (q_is, on GCRS axes).
absl::Status RunConvertAem(const ConvertOptions& options, const std::string& path, std::ostream& out,
                           Warnings* warnings);

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_CONVERT_COMMAND_H_
