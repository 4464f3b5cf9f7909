#include "client/cli/convert_command.h"

#include <array>
#include <functional>
#include <optional>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/rotation.h"
#include "core/samples.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "formats/csv_reader.h"
#include "formats/json_columns.h"
#include "formats/sample_readers.h"
#include "formats/time_scale_header.h"

namespace starref {
namespace {

void AppendQuaternion(std::string* out, const Eigen::Quaterniond& q) {
  const Eigen::Quaterniond c = Canonical(q);
  AppendCsvNumber(c.w(), out);
  AppendCsvNumber(c.x(), out);
  AppendCsvNumber(c.y(), out);
  AppendCsvNumber(c.z(), out);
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
  if (csv.Column("qw") || csv.Column("qx") || csv.Column("qy") || csv.Column("qz")) {
    ASSIGN_OR_RETURN(c.q_is, QuaternionColumns(csv));  // all four, or an error naming the missing one
  }
  if (aberration.any() && !c.q_is) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s:%d: --aberration corrects q_is, but the file has no qw, qx, qy, qz columns", csv.name(),
                        csv.header_line_number()));
  }
  if (aberration.vehicle) {
    std::array<int, 3> v;
    for (int k = 0; k < 3; ++k) {
      const char* name = std::array{"vel_n_mps", "vel_e_mps", "vel_d_mps"}[k];
      absl::StatusOr<int> column = csv.RequiredColumn(name);
      if (!column.ok()) {
        return absl::InvalidArgumentError(absl::StrCat(column.status().message(), " (needed by --aberration vehicle)"));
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
absl::StatusOr<std::optional<double>> OptionalNumber(const CsvReader& csv, const std::optional<int>& column) {
  if (!column.has_value() || csv.Field(*column).empty()) return std::optional<double>();
  ASSIGN_OR_RETURN(const double v, csv.Number(*column));
  return std::optional<double>(v);
}

// One validated input row.
struct ParsedRow {
  std::string text;  // the input fields as given, joined by commas
  ReferenceSample sample;
  int64_t time_ns = 0;  // in the file's scale (for the remote path)
  double lat_deg = 0, lon_deg = 0, alt_m = 0;
  std::optional<std::array<double, 4>> q_is_as_given;  // before normalisation: what a server is sent
};

class RowParser {
 public:
  RowParser(CsvReader* csv, const Columns* cols, const ConvertOptions* options)
      : csv_(*csv), cols_(*cols), options_(*options) {}

  // The next row, nullopt at the end.
  absl::StatusOr<std::optional<ParsedRow>> Next(Warnings* warnings) {
    if (!csv_.Next()) return std::optional<ParsedRow>();
    RETURN_IF_ERROR(csv_.CheckFieldCount());
    const auto at = [&](int column, const absl::Status& s) { return s.ok() ? s : csv_.Locate(column, s); };
    ParsedRow r;
    absl::StatusOr<TaiTime> t = ParseTimeText(options_.time_scale, csv_.Field(cols_.time), warnings);
    RETURN_IF_ERROR(at(cols_.time, t.status()));
    if (options_.time_scale == TimeScale::kUtc && !LooksLikeIsoDate(csv_.Field(cols_.time))) {
      if (!first_posix_utc_) first_posix_utc_ = *t;
      RETURN_IF_ERROR(at(cols_.time, CheckNoLeapSecondBetween(*first_posix_utc_, *t)));
    }
    ASSIGN_OR_RETURN(r.lat_deg, csv_.Number(cols_.lat));
    ASSIGN_OR_RETURN(r.lon_deg, csv_.Number(cols_.lon));
    ASSIGN_OR_RETURN(r.alt_m, csv_.Number(cols_.alt));
    if (cols_.q_is) {
      std::array<double, 4> c;
      for (int k = 0; k < 4; ++k) {
        ASSIGN_OR_RETURN(c[k], csv_.Number((*cols_.q_is)[k]));
      }
      r.q_is_as_given = TrackerQuaternionFromColumns(options_.conventions, c);
    }
    SampleValue bad = SampleValue::kNone;
    absl::StatusOr<ReferenceSample> sample =
        ReferenceSampleFromValues(*t, r.lat_deg, r.lon_deg, r.alt_m, r.q_is_as_given,
                                  cols_.q_is ? options_.quaternion_norm.ToleranceFor(csv_, *cols_.q_is) : 0, &bad);
    if (!sample.ok()) {
      const int column = bad == SampleValue::kLatitude    ? cols_.lat
                         : bad == SampleValue::kLongitude ? cols_.lon
                         : bad == SampleValue::kAltitude  ? cols_.alt
                                                          : (*cols_.q_is)[0];
      return csv_.Locate(column, options_.quaternion_norm.Explain(sample.status()));
    }
    r.sample = std::move(*sample);
    ASSIGN_OR_RETURN(r.sample.per_sample_eop.ut1_minus_utc_s, OptionalNumber(csv_, cols_.dut1));
    ASSIGN_OR_RETURN(r.sample.per_sample_eop.xp_arcsec, OptionalNumber(csv_, cols_.xp));
    ASSIGN_OR_RETURN(r.sample.per_sample_eop.yp_arcsec, OptionalNumber(csv_, cols_.yp));
    if (cols_.velocity_ned) {
      for (int k = 0; k < 3; ++k) {
        ASSIGN_OR_RETURN(r.sample.velocity_ned_mps[k], csv_.Number((*cols_.velocity_ned)[k]));
      }
    }
    for (size_t i = 0; i < csv_.field_count(); ++i) {
      if (i > 0) r.text.push_back(',');
      const absl::string_view field = csv_.Field(static_cast<int>(i));
      r.text.append(field.data(), field.size());
    }
    return std::optional<ParsedRow>(std::move(r));
  }

  CsvReader& csv() { return csv_; }
  int time_column() const { return cols_.time; }

 private:
  CsvReader& csv_;
  const Columns& cols_;
  const ConvertOptions& options_;
  std::optional<TaiTime> first_posix_utc_;
};

void WriteRow(const ParsedRow& r, const Eigen::Quaterniond& q_ni, const std::optional<Eigen::Quaterniond>& q_ns,
              std::optional<double> aberration_rad, std::string* row, std::ostream& out) {
  *row = r.text;
  AppendQuaternion(row, q_ni);
  if (q_ns) {
    AppendQuaternion(row, *q_ns);
    const EulerZyx e = EulerFromQuaternion(Canonical(*q_ns));  // the printed representative
    AppendCsvNumber(e.roll * kRadToDeg, row);
    AppendCsvNumber(e.pitch * kRadToDeg, row);
    AppendCsvNumber(e.yaw * kRadToDeg, row);
    if (aberration_rad) AppendCsvNumber(*aberration_rad * kRadToArcsec, row);
  }
  row->push_back('\n');
  out << *row;
}

// Converts the rows `next` gives (nullopt at the end) under the header `header` (the input's
// columns). `locate` adds where a row came from to a conversion's error.
absl::Status ConvertRows(const ConvertOptions& options, std::string header, bool with_q_is,
                         const std::function<absl::StatusOr<std::optional<ParsedRow>>()>& next,
                         const std::function<absl::Status(const absl::Status&)>& locate, std::ostream& out,
                         Warnings* warnings) {
  header += ",ni_qw,ni_qx,ni_qy,ni_qz";
  if (with_q_is) header += ",ns_qw,ns_qx,ns_qy,ns_qz,roll_deg,pitch_deg,yaw_deg";
  if (options.aberration.any()) header += ",aberration_arcsec";
  out << CsvPreamble(options.time_scale) << '\n' << header << '\n';
  std::string row;
  if (options.remote) {
    // Chunks of rows to the server's ConvertReference; the same computation as below.
    constexpr size_t kChunk = 10000;
    std::vector<ParsedRow> chunk;
    bool more = true;
    while (more) {
      chunk.clear();
      while (chunk.size() < kChunk) {
        ASSIGN_OR_RETURN(std::optional<ParsedRow> r, next());
        if (!r) {
          more = false;
          break;
        }
        absl::StatusOr<int64_t> ns = FromTai(options.time_scale, r->sample.t, nullptr);
        if (!ns.ok()) return locate(ns.status());
        r->time_ns = *ns;
        chunk.push_back(std::move(*r));
      }
      if (chunk.empty()) break;
      ASSIGN_OR_RETURN(const RemoteConversion converted, options.remote(chunk.size(), [&](size_t i) {
        const ParsedRow& r = chunk[i];
        std::optional<Eigen::Quaterniond> q_is;
        if (r.q_is_as_given) {
          const std::array<double, 4> q = ComponentsForUnitNormCheck(*r.q_is_as_given, *r.sample.q_is);
          q_is = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
        }
        return RemoteRow{r.time_ns, r.lat_deg, r.lon_deg, r.alt_m, q_is};
      }));
      for (size_t i = 0; i < chunk.size(); ++i) {
        WriteRow(chunk[i], converted.q_ni[i],
                 chunk[i].sample.q_is ? std::optional<Eigen::Quaterniond>(converted.q_ns[i]) : std::nullopt,
                 std::nullopt, &row, out);
      }
      for (const std::string& w : converted.warnings) warnings->Add(w);
    }
  } else {
    ReferenceConverter converter(options.frame_model, options.aberration);
    const EarthOrientationProvider eop(options.eop_table, options.eop_constants, options.eop_outside);
    while (true) {
      ASSIGN_OR_RETURN(std::optional<ParsedRow> r, next());
      if (!r) break;
      absl::StatusOr<ReferenceAttitudes> a = ConvertReferenceSample(converter, eop, r->sample, warnings);
      if (!a.ok()) return locate(a.status());
      WriteRow(*r, a->q_ni, a->q_ns, a->aberration_rad, &row, out);
    }
  }
  if (!out) return absl::DataLossError("writing the output failed");
  return absl::OkStatus();
}

}  // namespace

absl::Status RunConvert(const ConvertOptions& options, std::istream& in, const std::string& in_name, std::ostream& out,
                        Warnings* warnings) {
  if (options.position) {
    return absl::InvalidArgumentError(
        absl::StrFormat("--position is for a CCSDS AEM input, which has no positions; %s is CSV: give its "
                        "positions as lat_deg, lon_deg, alt_m columns",
                        in_name));
  }
  ASSIGN_OR_RETURN(CsvReader csv, CsvReader::Open(&in, in_name));
  ASSIGN_OR_RETURN(const Columns cols, FindColumns(csv, options.aberration));
  if (options.remote && (options.aberration.any() || cols.dut1 || cols.xp || cols.yp)) {
    return absl::InvalidArgumentError(
        "convert --server takes neither --aberration nor per-row dut1_s, xp_arcsec, yp_arcsec: convert offline");
  }
  std::string header;
  for (const std::string& h : csv.header()) {
    if (!header.empty()) header.push_back(',');
    header += h;
  }
  RowParser parser(&csv, &cols, &options);
  return ConvertRows(
      options, header, cols.q_is.has_value(), [&] { return parser.Next(warnings); },
      [&](const absl::Status& s) { return csv.Locate(parser.time_column(), s); }, out, warnings);
}

absl::Status RunConvertAem(const ConvertOptions& options, const std::string& path, std::ostream& out,
                           Warnings* warnings) {
  if (!options.position) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s is a CCSDS AEM, which has no positions: give the site with --position LAT_DEG,LON_DEG,ALT_M", path));
  }
  if (options.aberration.vehicle) {
    return absl::InvalidArgumentError("--aberration vehicle needs the vehicle's velocity, which an AEM does not hold");
  }
  if (options.remote && options.aberration.any()) {
    return absl::InvalidArgumentError("convert --server takes no --aberration: convert offline");
  }
  ASSIGN_OR_RETURN(IhdstReader reader, IhdstReader::Open(path, options.time_scale, options.quaternion_norm, options.conventions));
  const FixedPosition& site = *options.position;
  std::string site_text;
  for (const double v : {site.lat_deg, site.lon_deg, site.alt_m}) AppendCsvNumber(v, &site_text);
  const auto next = [&]() -> absl::StatusOr<std::optional<ParsedRow>> {
    std::array<double, 4> printed;
    ASSIGN_OR_RETURN(const std::optional<IhdstSample> s, reader.Next(warnings, &printed));
    if (!s) return std::optional<ParsedRow>();
    ParsedRow r;
    r.lat_deg = site.lat_deg;
    r.lon_deg = site.lon_deg;
    r.alt_m = site.alt_m;
    r.q_is_as_given = printed;
    const std::array<double, 4> q_is{s->q_is.w(), s->q_is.x(), s->q_is.y(), s->q_is.z()};
    ASSIGN_OR_RETURN(r.sample,
                     ReferenceSampleFromValues(s->t, r.lat_deg, r.lon_deg, r.alt_m, q_is, kUnitNormTolerance));
    r.text = SampleTimeText(s->t, options.time_scale) + site_text;
    for (const double c : printed) AppendCsvNumber(c, &r.text);
    return std::optional<ParsedRow>(std::move(r));
  };
  return ConvertRows(
      options, "time,lat_deg,lon_deg,alt_m,qw,qx,qy,qz", true, next,
      [&](const absl::Status& s) {
        return absl::Status(s.code(), absl::StrFormat("%s: %s", reader.Where(), s.message()));
      },
      out, warnings);
}

}  // namespace starref
