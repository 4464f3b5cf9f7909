// translation.h — between the API (starref.v1 protos) and the core's types, in both directions.
// The only file that includes both worlds: the server and the client translate here and nowhere
// else. Errors name the field and the sample index, e.g.
// "batch.ihdst[17].q_is norm = 0.93; must be within 1e-06 of 1".
#ifndef STARREF_PROTO_TRANSLATION_H_
#define STARREF_PROTO_TRANSLATION_H_

#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "core/align.h"
#include "core/assessment.h"
#include "core/eop.h"
#include "core/flight_assessment.h"
#include "starref/v1/starref.pb.h"

namespace starref {

absl::StatusOr<TimeScale> TimeScaleFromProto(int value, absl::string_view field);
v1::TimeScale TimeScaleToProto(TimeScale scale);
absl::StatusOr<FrameModel> FrameModelFromProto(int value, absl::string_view field);
v1::FrameModel FrameModelToProto(FrameModel model);
v1::Observability ObservabilityToProto(Observability o);
v1::Verdict VerdictToProto(Verdict v);

// A session's assessment options (defaults for zero fields), validated.
absl::StatusOr<AssessmentOptions> AssessmentOptionsFromProto(const v1::SessionConfig& config);

// The Earth orientation of a session: its own table (from rows) and constants. `server_table`
// (may be null) is used when the session carries no rows.
struct SessionEarthOrientation {
  std::optional<EopTable> own_table;
  const EopTable* server_table = nullptr;
  EopConstants constants;
  EopOutsidePolicy outside = EopOutsidePolicy::kNearestWithWarning;
  EarthOrientationProvider Provider() const {
    return EarthOrientationProvider(own_table ? &*own_table : server_table, constants, outside);
  }
  std::string SourceText() const {
    if (own_table) {
      return EarthOrientationSourceText(
          &*own_table, constants, absl::StrCat("the ", own_table->rows().size(), " daily rows sent with the session"));
    }
    return EarthOrientationSourceText(server_table, constants);
  }
};
absl::StatusOr<SessionEarthOrientation> EarthOrientationFromProto(const v1::EarthOrientationConfig& config,
                                                                  const EopTable* server_table,
                                                                  absl::string_view field);
void EarthOrientationToProto(const std::vector<EopRow>& rows, const EopConstants& constants,
                             v1::EarthOrientationConfig* out);

// Sample columns → validated core samples. Times are nanoseconds of `scale`.
absl::StatusOr<std::vector<IhdstSample>> IhdstFromProto(const v1::IhdstColumns& columns, TimeScale scale,
                                                        absl::string_view field, Warnings* warnings);
absl::StatusOr<std::vector<InsSample>> InsFromProto(const v1::InsColumns& columns, TimeScale scale,
                                                    absl::string_view field, Warnings* warnings);
// Core samples → columns (the INS as quaternions). Fails for a UTC instant inside a leap second.
absl::Status IhdstToProto(const IhdstSample& sample, TimeScale scale, v1::IhdstColumns* out);
absl::Status InsToProto(const InsSample& sample, TimeScale scale, v1::InsColumns* out);

v1::AssessmentSummary SummaryToProto(const AssessmentResult& result);
// The summary's ins_error: the model, the INS's spread, its Allan deviation and the spec's result.
v1::InsErrorReport InsErrorReportToProto(const AssessmentResult& result);
v1::InsSpecification InsSpecToProto(const InsSpec& spec);
v1::DiagnosisCause DiagnosisCauseToProto(DiagnosisCause cause);
// Each convention as its command-line value ("q_si"); the defaults left empty.
v1::InputConventions InputConventionsToProto(const InputConventions& c);
// Errors name config.input_conventions.FIELD, the value and the choices.
absl::StatusOr<InputConventions> InputConventionsFromProto(const v1::InputConventions& c);
v1::EulerAnglesDeg AnglesToProto(double roll_rad, double pitch_rad, double yaw_rad);
v1::AttitudeErrorStatistics StatisticsToProto(const AttitudeErrorStatistics& s);
// The first kMaxWarningsListed of `warnings`, then one line counting the rest.
void AddWarnings(const std::vector<std::string>& warnings, google::protobuf::RepeatedPtrField<std::string>* out);
// Fills the estimate fields of a running estimate.
void EstimateToProto(const Estimate& estimate, v1::RunningEstimate* out);
// Its verdict, reasons and fit.
void VerdictToProto(const VerdictReport& report, const Estimate& estimate, v1::RunningEstimate* out);
void AppendAttitudeError(const EpochError& e, TimeScale scale, v1::AttitudeErrorColumns* out);

// The summary JSON of design §9: proto3 JSON, proto field names, every field printed, one line.
std::string SummaryJson(const v1::AssessmentSummary& summary);
// Any message as one line of proto3 JSON with the proto field names.
std::string MessageJson(const google::protobuf::Message& message);
// Proto3 JSON into `message` (field names as in the proto or lowerCamel; unknown fields refused):
// INVALID_ARGUMENT naming what the parser found wrong.
absl::Status ParseMessageJson(absl::string_view json, google::protobuf::Message* message);

}  // namespace starref

#endif  // STARREF_PROTO_TRANSLATION_H_
