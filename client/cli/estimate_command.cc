#include "client/cli/estimate_command.h"

#include <fstream>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "formats/file_util.h"
#include "formats/sample_readers.h"
#include "formats/time_scale_header.h"

namespace starref {
namespace {

// Pushes both files into a pass, merged in time order on the IHDST clock.
absl::Status FeedFiles(const EstimateFiles& files, double pairing_time_offset_s, FlightAssessment& pass,
                       Warnings* warnings, InputCounts* counts) {
  const InputConventions& conventions = pass.options().conventions;
  ASSIGN_OR_RETURN(IhdstReader ihdst,
                   IhdstReader::Open(files.ihdst, files.ihdst_scale, files.quaternion_norm, conventions));
  ASSIGN_OR_RETURN(InsReader ins, InsReader::Open(files.ins, files.ins_scale, files.quaternion_norm, conventions));
  const int64_t offset_ns = std::llround(pairing_time_offset_s * 1e9);
  ASSIGN_OR_RETURN(std::optional<IhdstSample> next_ihdst, ihdst.Next(warnings));
  ASSIGN_OR_RETURN(std::optional<InsSample> next_ins, ins.Next(warnings));
  while (next_ihdst || next_ins) {
    if (next_ins && (!next_ihdst || next_ins->t.ns + offset_ns <= next_ihdst->t.ns)) {
      RETURN_IF_ERROR(pass.AddIns(*next_ins));
      ++counts->ins;
      ASSIGN_OR_RETURN(next_ins, ins.Next(warnings));
    } else {
      RETURN_IF_ERROR(pass.AddIhdst(*next_ihdst));
      ++counts->ihdst;
      ASSIGN_OR_RETURN(next_ihdst, ihdst.Next(warnings));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<AssessmentResult> RunEstimate(const EstimateFiles& files, const AssessmentOptions& given,
                                             const EopChoice& eop,
                                             const std::function<void(const EpochError&)>& on_error,
                                             InputCounts* counts) {
  AssessmentOptions options = given;
  {
    ASSIGN_OR_RETURN(const InsReader ins,
                     InsReader::Open(files.ins, files.ins_scale, files.quaternion_norm, options.conventions));
    options.ins_euler = ins.euler();
  }
  InputCounts read;
  const TimeScale scale = files.ihdst_scale;
  const bool errors_json = absl::EndsWithIgnoreCase(files.errors_out, ".json");
  std::unique_ptr<OutputFile> errors;
  if (!files.errors_out.empty()) {
    ASSIGN_OR_RETURN(errors, OutputFile::Open(files.errors_out));
    if (!errors_json) errors->stream() << CsvPreamble(scale) << '\n' << kAttitudeErrorCsvHeader << '\n';
  }
  const bool reference = !files.reference_out.path.empty();
  if (reference) RETURN_IF_ERROR(CheckReferenceRequest(files.reference_out));
  std::vector<EpochError> kept;  // for the JSON errors
  std::vector<TimedAttitude> q_ng_reference;
  Warnings reader_warnings;
  const EarthOrientationProvider provider = eop.Provider();
  ASSIGN_OR_RETURN(AssessmentResult result, AssessFlight(
                                                options, provider,
                                                [&](FlightAssessment& pass) {
                                                  reader_warnings = Warnings();  // each pass reads the files again
                                                  read = InputCounts();
                                                  return FeedFiles(files, pass.pairing_time_offset_s(), pass,
                                                                   &reader_warnings, &read);
                                                },
                                                [&](const EpochError& e) {
                                                  if (errors && !errors_json) {
                                                    errors->stream() << AttitudeErrorCsvRow(e, scale) << '\n';
                                                  }
                                                  if (errors_json) kept.push_back(e);
                                                  if (reference)
                                                    q_ng_reference.push_back({TaiTime{e.t_ns}, e.q_ng_reference});
                                                  if (on_error) on_error(e);
                                                }));
  if (counts != nullptr) *counts = read;
  if (errors) {
    if (errors_json) WriteAttitudeErrorsJson(errors->stream(), scale, kept);
    RETURN_IF_ERROR(errors->Commit());
  }
  if (reference) {
    RETURN_IF_ERROR(WriteReference(files.reference_out, q_ng_reference, files.ihdst, scale, files.quaternion_norm,
                                   options, provider, result, &reader_warnings));
  }
  reader_warnings.Merge(result.warnings);
  result.warnings = std::move(reader_warnings);
  return result;
}

}  // namespace starref
