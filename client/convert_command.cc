#include "client/convert_command.h"

#include <array>
#include <charconv>
#include <optional>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/csv_reader.h"
#include "core/checks.h"
#include "core/rotation.h"
#include "core/status_macros.h"
#include "core/units.h"

namespace starref {
namespace {

// Shortest text that reads back to the same double.
void AppendNumber(std::string* out, double v) {
  std::array<char, 32> buf;
  const auto [end, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  out->push_back(',');
  out->append(buf.data(), end);
}

void AppendQuaternion(std::string* out, const Eigen::Quaterniond& q) {
  const Eigen::Quaterniond c = Canonical(q);
  AppendNumber(out, c.w());
  AppendNumber(out, c.x());
  AppendNumber(out, c.y());
  AppendNumber(out, c.z());
}

struct Columns {
  int time, lat, lon, alt;
  std::optional<std::array<int, 4>> q_is;
  std::optional<int> dut1, xp, yp;
  std::optional<std::array<int, 3>> velocity_ned;
};

absl::StatusOr<Columns> FindColumns(const CsvReader& csv, const AberrationTerms& aberration) {
  Columns c;
  ASSIGN_OR_RETURN(c.time, csv.RequiredColumn("time"));
  ASSIGN_OR_RETURN(c.lat, csv.RequiredColumn("lat_deg"));
  ASSIGN_OR_RETURN(c.lon, csv.RequiredColumn("lon_deg"));
  ASSIGN_OR_RETURN(c.alt, csv.RequiredColumn("alt_m"));
  const std::optional<int> qw = csv.Column("qw");
  const std::optional<int> qx = csv.Column("qx");
  const std::optional<int> qy = csv.Column("qy");
  const std::optional<int> qz = csv.Column("qz");
  if (qw || qx || qy || qz) {
    for (const char* name : {"qw", "qx", "qy", "qz"}) {
      RETURN_IF_ERROR(csv.RequiredColumn(name).status());
    }
    c.q_is = std::array<int, 4>{*qw, *qx, *qy, *qz};
  }
  if (aberration.any() && !c.q_is) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s:1: --aberration corrects q_is, but the file has no qw, qx, qy, qz columns", csv.name()));
  }
  if (aberration.vehicle) {
    std::array<int, 3> v;
    for (int k = 0; k < 3; ++k) {
      const char* name = std::array{"vel_n_mps", "vel_e_mps", "vel_d_mps"}[k];
      absl::StatusOr<int> column = csv.RequiredColumn(name);
      if (!column.ok()) {
        return absl::InvalidArgumentError(
            absl::StrCat(column.status().message(), " (needed by --aberration vehicle)"));
      }
      v[k] = *column;
    }
    c.velocity_ned = v;
  }
  c.dut1 = csv.Column("dut1_s");
  c.xp = csv.Column("xp_arcsec");
  c.yp = csv.Column("yp_arcsec");
  return c;
}

// An optional per-row number: absent column or empty field → nullopt.
absl::StatusOr<std::optional<double>> OptionalNumber(const CsvReader& csv,
                                                     const std::optional<int>& column) {
  if (!column.has_value() || csv.Field(*column).empty()) return std::optional<double>();
  ASSIGN_OR_RETURN(const double v, csv.Number(*column));
  return std::optional<double>(v);
}

}  // namespace

absl::Status RunConvert(const ConvertOptions& options, std::istream& in, const std::string& in_name,
                        std::ostream& out, Warnings* warnings) {
  ASSIGN_OR_RETURN(CsvReader csv, CsvReader::Open(&in, in_name));
  ASSIGN_OR_RETURN(const Columns cols, FindColumns(csv, options.aberration));

  std::string header;
  for (const std::string& h : csv.header()) {
    if (!header.empty()) header.push_back(',');
    header += h;
  }
  header += ",ni_qw,ni_qx,ni_qy,ni_qz";
  if (cols.q_is) header += ",ns_qw,ns_qx,ns_qy,ns_qz,roll_deg,pitch_deg,yaw_deg";
  if (options.aberration.any()) header += ",aberration_arcsec";
  out << header << '\n';

  ReferenceConverter converter(options.frame_model, options.aberration);
  const EarthOrientationProvider eop(options.eop_table, options.eop_constants, options.eop_outside);
  std::optional<TaiTime> first_posix_utc;  // the first numeric UTC time, for the leap-second check
  std::string row;
  while (csv.Next()) {
    if (csv.field_count() != csv.header().size()) {
      return csv.ErrorAt(static_cast<int>(csv.field_count()) - 1,
                         absl::StrFormat("the row has %d fields; the header has %d",
                                         csv.field_count(), csv.header().size()));
    }
    const auto at = [&](int column, const absl::Status& s) { return csv.Locate(column, s); };
    absl::StatusOr<TaiTime> t = ParseTimeText(options.time_scale, csv.Field(cols.time), warnings);
    if (!t.ok()) return at(cols.time, t.status());
    if (options.time_scale == TimeScale::kUtc && !LooksLikeIsoDate(csv.Field(cols.time))) {
      if (!first_posix_utc) first_posix_utc = *t;
      if (absl::Status s = CheckNoLeapSecondBetween(*first_posix_utc, *t); !s.ok()) {
        return at(cols.time, s);
      }
    }
    ASSIGN_OR_RETURN(const double lat, csv.Number(cols.lat));
    ASSIGN_OR_RETURN(const double lon, csv.Number(cols.lon));
    ASSIGN_OR_RETURN(const double alt, csv.Number(cols.alt));
    const auto checked = [&](int column, const absl::Status& st) {
      return st.ok() ? st : csv.Locate(column, st);
    };
    RETURN_IF_ERROR(checked(cols.lat, CheckInRange(lat, -90, 90, "lat_deg")));
    RETURN_IF_ERROR(checked(cols.lon, CheckInRange(lon, kMinLongitudeDeg, kMaxLongitudeDeg, "lon_deg")));
    RETURN_IF_ERROR(checked(cols.alt, CheckInRange(alt, kMinAltitudeM, kMaxAltitudeM, "alt_m")));
    ASSIGN_OR_RETURN(const GeodeticPosition position, GeodeticFromDegrees(lat, lon, alt, "row"));
    EopConstants per_row;
    ASSIGN_OR_RETURN(per_row.dut1_s, OptionalNumber(csv, cols.dut1));
    ASSIGN_OR_RETURN(per_row.xp_arcsec, OptionalNumber(csv, cols.xp));
    ASSIGN_OR_RETURN(per_row.yp_arcsec, OptionalNumber(csv, cols.yp));
    absl::StatusOr<EarthOrientation> eo = eop.At(*t, per_row, warnings);
    if (!eo.ok()) return at(cols.time, eo.status());

    const Eigen::Quaterniond q_ni = converter.Qni(*t, position, *eo);
    row.clear();
    for (size_t i = 0; i < csv.field_count(); ++i) {
      if (i > 0) row.push_back(',');
      const absl::string_view field = csv.Field(static_cast<int>(i));
      row.append(field.data(), field.size());
    }
    AppendQuaternion(&row, q_ni);
    if (cols.q_is) {
      std::array<double, 4> c;
      for (int k = 0; k < 4; ++k) {
        ASSIGN_OR_RETURN(c[k], csv.Number((*cols.q_is)[k]));
      }
      absl::StatusOr<Eigen::Quaterniond> q_is =
          NormalizedUnitQuaternion(c[0], c[1], c[2], c[3], "q_is");
      if (!q_is.ok()) return at((*cols.q_is)[0], q_is.status());
      Eigen::Vector3d velocity_ned = Eigen::Vector3d::Zero();
      if (cols.velocity_ned) {
        for (int k = 0; k < 3; ++k) {
          ASSIGN_OR_RETURN(velocity_ned[k], csv.Number((*cols.velocity_ned)[k]));
        }
      }
      double aberration_rad = 0;
      const Eigen::Quaterniond q_ns =
          options.aberration.any()
              ? converter.Qns(*t, position, *eo, *q_is, velocity_ned, &aberration_rad, warnings)
              : q_ni * *q_is;
      AppendQuaternion(&row, q_ns);
      const EulerZyx e = EulerFromQuaternion(q_ns);
      AppendNumber(&row, e.roll * kRadToDeg);
      AppendNumber(&row, e.pitch * kRadToDeg);
      AppendNumber(&row, e.yaw * kRadToDeg);
      if (options.aberration.any()) AppendNumber(&row, aberration_rad * kRadToArcsec);
    }
    row.push_back('\n');
    out << row;
  }
  if (!out) return absl::DataLossError("writing the output failed");
  return absl::OkStatus();
}

}  // namespace starref
