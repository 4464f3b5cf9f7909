#include "client/cli/reference_export.h"

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/frames.h"
#include "core/rotation.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "core/version.h"
#include "formats/file_util.h"
#include "formats/json_columns.h"
#include "formats/time_scale_header.h"

namespace starref {
namespace {

enum class ReferenceFileType { kAem, kCsv, kJson };

absl::StatusOr<ReferenceFileType> FileType(const std::string& path) {
  const std::string lower = absl::AsciiStrToLower(path);
  if (absl::EndsWith(lower, ".aem")) return ReferenceFileType::kAem;
  if (absl::EndsWith(lower, ".csv")) return ReferenceFileType::kCsv;
  if (absl::EndsWith(lower, ".json")) return ReferenceFileType::kJson;
  return absl::InvalidArgumentError(absl::StrFormat(
      "--reference-out %s: name the file .aem (CCSDS AEM 2.0), .csv or .json (NED), which says what to write", path));
}

absl::string_view FrameName(ReferenceFrame frame) {
  switch (frame) {
    case ReferenceFrame::kItrf: return "ITRF";
    case ReferenceFrame::kGcrf: return "GCRF";
    case ReferenceFrame::kEme2000: return "EME2000";
  }
  return "ITRF";
}

// q_ig = q_is ⊗ X̂ at each epoch of `q_ng_reference`, the tracker file read again (the epochs are
// tracker epochs, so each is found exactly).
absl::StatusOr<std::vector<TimedAttitude>> InertialReference(const std::vector<TimedAttitude>& q_ng_reference,
                                                             const std::string& ihdst_path, TimeScale scale,
                                                             const QuaternionNormRule& rule,
                                                             const InputConventions& conventions,
                                                             const Eigen::Quaterniond& q_sg) {
  ASSIGN_OR_RETURN(IhdstReader tracker, IhdstReader::Open(ihdst_path, scale, rule, conventions));
  std::vector<TimedAttitude> out;
  out.reserve(q_ng_reference.size());
  std::optional<IhdstSample> s;
  for (const TimedAttitude& epoch : q_ng_reference) {
    while (!s || s->t < epoch.t) {
      ASSIGN_OR_RETURN(s, tracker.Next(nullptr));
      if (!s) break;
    }
    if (!s || s->t != epoch.t) {
      return absl::InternalError(
          absl::StrFormat("%s: the tracker sample of paired epoch %s was not found on reading it "
                          "again",
                          ihdst_path, FormatIsoUtc(epoch.t)));
    }
    out.push_back({epoch.t, s->q_is * q_sg});
  }
  return out;
}

}  // namespace

absl::StatusOr<ReferenceFrame> ParseReferenceFrame(absl::string_view name) {
  const std::string n = absl::AsciiStrToUpper(absl::StripAsciiWhitespace(name));
  if (n == "ITRF") return ReferenceFrame::kItrf;
  if (n == "GCRF") return ReferenceFrame::kGcrf;
  if (n == "EME2000" || n == "J2000") return ReferenceFrame::kEme2000;
  return absl::InvalidArgumentError(absl::StrFormat("--reference-frame = \"%s\"; must be ITRF, GCRF or EME2000", name));
}

absl::Status CheckReferenceRequest(const ReferenceRequest& request) {
  ASSIGN_OR_RETURN(const ReferenceFileType type, FileType(request.path));
  if (request.frame && type != ReferenceFileType::kAem) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "--reference-frame is for --reference-out F.aem; %s is written in NED (the frame a CSV or JSON reference "
        "has)",
        request.path));
  }
  return absl::OkStatus();
}

absl::Status WriteReference(const ReferenceRequest& request, const std::vector<TimedAttitude>& q_ng_reference,
                            const std::string& ihdst_path, TimeScale scale, const QuaternionNormRule& rule,
                            const AssessmentOptions& options, const EarthOrientationProvider& eop,
                            const AssessmentResult& result, Warnings* warnings) {
  ASSIGN_OR_RETURN(const ReferenceFileType type, FileType(request.path));
  ASSIGN_OR_RETURN(const std::unique_ptr<OutputFile> file, OutputFile::Open(request.path));
  std::ostream& out = file->stream();
  const auto euler_deg = [](const Eigen::Quaterniond& q) {
    const EulerZyx e = EulerFromQuaternion(Canonical(q));
    return std::array<double, 3>{e.roll * kRadToDeg, e.pitch * kRadToDeg, e.yaw * kRadToDeg};
  };
  if (type == ReferenceFileType::kCsv) {
    out << CsvPreamble(scale) << "\n# reference attitude of the INS body (g) in NED: the star tracker through the "
        << "estimated installation error, C_g^n = A X\ntime,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg\n";
    std::string line;
    for (const TimedAttitude& a : q_ng_reference) {
      const Eigen::Quaterniond q = Canonical(a.q_ab);
      line = SampleTimeText(a.t, scale);
      for (const double v : {q.w(), q.x(), q.y(), q.z()}) AppendCsvNumber(v, &line);
      for (const double v : euler_deg(q)) AppendCsvNumber(v, &line);
      line.push_back('\n');
      out << line;
    }
    return file->Commit();
  }
  if (type == ReferenceFileType::kJson) {
    std::vector<JsonColumn> columns;
    columns.push_back({"time", [&](size_t i, std::string* o) { AppendJsonTime(q_ng_reference[i].t, scale, o); }});
    for (int k = 0; k < 4; ++k) {
      columns.push_back({std::array{"qw", "qx", "qy", "qz"}[k], [&, k](size_t i, std::string* o) {
                           const Eigen::Quaterniond q = Canonical(q_ng_reference[i].q_ab);
                           AppendShortestNumber(std::array{q.w(), q.x(), q.y(), q.z()}[k], o);
                         }});
    }
    for (int k = 0; k < 3; ++k) {
      columns.push_back({std::array{"roll_deg", "pitch_deg", "yaw_deg"}[k], [&, k](size_t i, std::string* o) {
                           AppendShortestNumber(euler_deg(q_ng_reference[i].q_ab)[k], o);
                         }});
    }
    WriteJsonColumns(out, scale,
                     {{"frame", JsonString("NED")},
                      {"attitude", JsonString("the INS body (g) relative to NED as the star tracker, through the "
                                              "estimated installation error, shows it: C_g^n = A X")}},
                     q_ng_reference.size(), columns);
    return file->Commit();
  }
  const ReferenceFrame frame = request.frame.value_or(ReferenceFrame::kItrf);
  ASSIGN_OR_RETURN(std::vector<TimedAttitude> q_frame_g,
                   InertialReference(q_ng_reference, ihdst_path, scale, rule, options.conventions, result.estimate.q_sg));
  if (frame == ReferenceFrame::kEme2000) {
    const Eigen::Quaterniond q_j2000_gcrs = QGcrsJ2000().conjugate();
    for (TimedAttitude& a : q_frame_g) a.q_ab = q_j2000_gcrs * a.q_ab;
  } else if (frame == ReferenceFrame::kItrf) {
    ReferenceConverter converter(options.frame_model);
    for (TimedAttitude& a : q_frame_g) {
      ASSIGN_OR_RETURN(const EarthOrientation eo, eop.At(a.t, warnings));
      a.q_ab = converter.Qei(a.t, eo) * a.q_ab;
    }
  }
  AemSegmentToWrite segment;
  if (!request.object_name.empty()) segment.object_name = request.object_name;
  segment.ref_frame_a = std::string(FrameName(frame));
  segment.ref_frame_b = "IMU_FRAME_1";
  segment.time_scale = scale;
  segment.created = TaiTime{0};
  if (absl::StatusOr<TaiTime> now = ToTai(TimeScale::kUtc, absl::ToUnixNanos(absl::Now()), nullptr); now.ok()) {
    segment.created = *now;
  }
  segment.header_comments = {absl::StrFormat("written_by: %s", kVersionLine),
                             absl::StrFormat("time_scale: %s", TimeScaleName(scale))};
  segment.metadata_comments = {
      "Reference attitude of the INS body (REF_FRAME_B = IMU_FRAME_1, the gyro and accelerometer axes): the star",
      "tracker's attitude through the installation error starref estimated, A X.",
      absl::StrFormat("Frame model %s%s.", FrameModelName(options.frame_model),
                      frame == ReferenceFrame::kItrf && options.frame_model == FrameModel::kPaper
                          ? " (no polar motion: REF_FRAME_A is the pseudo-Earth-fixed frame of the paper)"
                          : "")};
  WriteAem(out, segment, q_frame_g);
  return file->Commit();
}

}  // namespace starref
