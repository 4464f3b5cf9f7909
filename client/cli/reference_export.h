// reference_export.h — `starref estimate --reference-out F`: the reference attitude of the INS
// body at every paired epoch, A·X̂ (the tracker through the estimated installation error), for
// other tools. F.aem is a CCSDS AEM 2.0 with REF_FRAME_A = ITRF (or GCRF, EME2000:
// --reference-frame) and REF_FRAME_B = IMU_FRAME_1, the INS body; F.csv and F.json give C_g^n in
// NED as qw, qx, qy, qz and roll_deg, pitch_deg, yaw_deg.
#ifndef STARREF_CLIENT_CLI_REFERENCE_EXPORT_H_
#define STARREF_CLIENT_CLI_REFERENCE_EXPORT_H_

#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "core/flight_assessment.h"
#include "formats/aem_writer.h"
#include "formats/sample_readers.h"

namespace starref {

enum class ReferenceFrame { kItrf, kGcrf, kEme2000 };
// "ITRF", "GCRF", "EME2000" (also "J2000"), any case.
absl::StatusOr<ReferenceFrame> ParseReferenceFrame(absl::string_view name);

struct ReferenceRequest {
  std::string path;                     // .aem, .csv or .json
  std::optional<ReferenceFrame> frame;  // given: only for .aem
  std::string object_name;              // OBJECT_NAME of the AEM (the flight id)
};

// Checks the request before any work: its extension and frame.
absl::Status CheckReferenceRequest(const ReferenceRequest& request);

// Writes the reference. `q_ng_reference` holds A·X̂ (C_g^n) at every paired epoch in time order;
// an inertial or Earth-fixed frame reads the tracker file again for q_is at those epochs.
absl::Status WriteReference(const ReferenceRequest& request, const std::vector<TimedAttitude>& q_ng_reference,
                            const std::string& ihdst_path, TimeScale scale, const QuaternionNormRule& rule,
                            const AssessmentOptions& options, const EarthOrientationProvider& eop,
                            const AssessmentResult& result, Warnings* warnings);

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_REFERENCE_EXPORT_H_
