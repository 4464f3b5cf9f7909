#include "client/cli/estimate_command.h"

#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "formats/sample_readers.h"
#include "formats/time_scale_header.h"

namespace starref {
namespace {

// Pushes both files into a pass, merged in time order on the IHDST clock.
absl::Status FeedFiles(const EstimateFiles& files, double pairing_time_offset_s, FlightAssessment& pass,
                       Warnings* warnings, InputCounts* counts) {
  ASSIGN_OR_RETURN(IhdstReader ihdst, IhdstReader::Open(files.ihdst, files.ihdst_scale, files.quaternion_norm));
  ASSIGN_OR_RETURN(InsReader ins, InsReader::Open(files.ins, files.ins_scale, files.quaternion_norm));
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

absl::StatusOr<AssessmentResult> RunEstimate(const EstimateFiles& files, const AssessmentOptions& options,
                                             const EopChoice& eop,
                                             const std::function<void(const EpochError&)>& on_error,
                                             InputCounts* counts) {
  InputCounts read;
  const TimeScale scale = files.ihdst_scale;
  std::ofstream errors;
  if (!files.errors_out.empty()) {
    errors.open(files.errors_out);
    if (!errors) return absl::PermissionDeniedError(absl::StrFormat("%s: cannot write", files.errors_out));
    errors << TimeScaleComment(scale) << '\n' << kAttitudeErrorCsvHeader << '\n';
  }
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
                                                  if (errors.is_open()) errors << AttitudeErrorCsvRow(e, scale) << '\n';
                                                  if (on_error) on_error(e);
                                                }));
  if (counts != nullptr) *counts = read;
  if (errors.is_open() && !errors) return absl::DataLossError(absl::StrFormat("%s: write failed", files.errors_out));
  reader_warnings.Merge(result.warnings);
  result.warnings = std::move(reader_warnings);
  return result;
}

}  // namespace starref
