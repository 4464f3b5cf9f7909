#include "client/cli/remote_commands.h"

#include <chrono>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/batch_reader.h"
#include "client/cli/estimate_command.h"
#include "client/starref_client.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "formats/time_scale_header.h"
#include "google/protobuf/wrappers.pb.h"
#include "proto/translation.h"

namespace starref {
namespace {

absl::Status Remote(absl::string_view what, const absl::Status& s) {
  if (s.ok()) return s;
  return absl::Status(s.code(), absl::StrFormat("%s: %s (%s)", what, s.message(), absl::StatusCodeToString(s.code())));
}

// A JSON string literal, escaped by protobuf's printer (a wrapped string prints as one).
std::string JsonString(const std::string& text) {
  google::protobuf::StringValue value;
  value.set_value(text);
  return MessageJson(value);
}

std::string SessionLine(const v1::Session& s) {
  return absl::StrCat("{\"session_id\":", JsonString(s.session_id()),
                      ",\"flight_id\":", JsonString(s.config().flight_id()), ",\"state\":\"",
                      v1::SessionState_Name(s.state()), "\",\"epochs\":", MessageJson(s.epochs()),
                      ",\"ihdst_samples\":", s.ihdst_samples(), ",\"ins_samples\":", s.ins_samples(), "}");
}

}  // namespace

absl::StatusOr<v1::AssessmentSummary> SubmitOrStream(const RemoteFlight& f) {
  v1::SessionConfig config = f.config;
  if (f.eop.table) {
    // The rows covering the flight travel with the session, so it carries its own data.
    ASSIGN_OR_RETURN(const auto span, TimeSpan(f.ihdst, f.scale));
    const TaiTime day{kNanosPerDay};
    EarthOrientationToProto(f.eop.table->RowsCovering({span.first.ns - day.ns}, {span.second.ns + day.ns}),
                            f.eop.constants, config.mutable_earth_orientation());
  } else {
    EarthOrientationToProto({}, f.eop.constants, config.mutable_earth_orientation());
  }
  config.mutable_earth_orientation()->set_error_outside_table(f.eop.outside == EopOutsidePolicy::kError);
  const size_t batch_samples = f.batch_samples != 0 ? f.batch_samples : (f.print_estimates ? 250 : 2000);
  ASSIGN_OR_RETURN(std::unique_ptr<BatchReader> reader,
                   BatchReader::Open(f.ihdst, f.ins, f.scale, f.ins_scale, batch_samples, f.print_estimates ? 1.0 : 1e9,
                                     f.quaternion_norm));
  ClientOptions options = f.connection;
  options.on_retry = [](absl::string_view call, const absl::Status& failure, absl::Duration wait) {
    std::fprintf(stderr, "starref: %s: %s (%s); retrying in %.1f s\n", std::string(call).c_str(),
                 std::string(failure.message()).c_str(), absl::StatusCodeToString(failure.code()).c_str(),
                 absl::ToDoubleSeconds(wait));
  };
  StarrefClient client(f.server, options);
  absl::StatusOr<v1::Session> session =
      f.session_id.empty() ? client.CreateSession(config) : client.GetSession(f.session_id);
  RETURN_IF_ERROR(
      Remote(absl::StrCat(f.session_id.empty() ? "CreateSession on " : "GetSession on ", f.server), session.status()));
  const std::string id = session->session_id();
  Warnings warnings;
  std::optional<TaiTime> first;
  const auto wall_start = std::chrono::steady_clock::now();
  std::mutex print_mu;
  const absl::Status streamed = client.StreamBatches(
      id,
      [&]() -> absl::StatusOr<std::optional<v1::SampleBatch>> {
        ASSIGN_OR_RETURN(std::optional<v1::SampleBatch> batch, reader->Next(&warnings));
        if (batch && f.rate > 0) {
          if (!first) first = reader->batch_start();
          const double flight_s = reader->batch_start().SecondsSince(*first);
          std::this_thread::sleep_until(wall_start + std::chrono::duration<double>(flight_s / f.rate));
        }
        return batch;
      },
      [&](const v1::RunningEstimate& e) {
        if (!f.print_estimates) return;
        std::lock_guard<std::mutex> lock(print_mu);
        std::printf("%s\n", MessageJson(e).c_str());
        std::fflush(stdout);
      });
  RETURN_IF_ERROR(Remote(absl::StrCat("StreamSamples to session ", id), streamed));
  absl::StatusOr<v1::AssessmentSummary> summary = client.FinalizeSession(id);
  RETURN_IF_ERROR(Remote(absl::StrCat("FinalizeSession ", id), summary.status()));
  std::printf("%s\n", SummaryJson(*summary).c_str());
  return summary;
}

RemoteConverterFn MakeRemoteConverter(std::shared_ptr<StarrefClient> client, TimeScale scale, FrameModel model,
                                      const EopChoice* eop) {
  return [client, scale, model, eop](size_t n,
                                     const std::function<RemoteRow(size_t)>& row) -> absl::StatusOr<RemoteConversion> {
    v1::ConvertReferenceRequest req;
    req.set_time_scale(TimeScaleToProto(scale));
    req.set_frame_model(FrameModelToProto(model));
    bool with_q = false;
    std::optional<TaiTime> first, last;
    for (size_t i = 0; i < n; ++i) {
      const RemoteRow r = row(i);
      req.add_time_ns(r.time_ns);
      req.add_lat_deg(r.lat_deg);
      req.add_lon_deg(r.lon_deg);
      req.add_alt_m(r.alt_m);
      if (i == 0) with_q = r.q_is.has_value();
      if (with_q) {
        req.add_q_is_w(r.q_is->w());
        req.add_q_is_x(r.q_is->x());
        req.add_q_is_y(r.q_is->y());
        req.add_q_is_z(r.q_is->z());
      }
      absl::StatusOr<TaiTime> t = ToTai(scale, r.time_ns, nullptr);
      if (t.ok()) {
        if (!first || *t < *first) first = *t;
        if (!last || *t > *last) last = *t;
      }
    }
    std::vector<EopRow> rows;
    if (eop->table && first) rows = eop->table->RowsCovering({first->ns - kNanosPerDay}, {last->ns + kNanosPerDay});
    EarthOrientationToProto(rows, eop->constants, req.mutable_earth_orientation());
    req.mutable_earth_orientation()->set_error_outside_table(eop->outside == EopOutsidePolicy::kError);
    absl::StatusOr<v1::ConvertReferenceResponse> resp = client->ConvertReference(req);
    RETURN_IF_ERROR(Remote("ConvertReference", resp.status()));
    RemoteConversion out;
    for (int i = 0; i < resp->q_ni_w_size(); ++i) {
      out.q_ni.emplace_back(resp->q_ni_w(i), resp->q_ni_x(i), resp->q_ni_y(i), resp->q_ni_z(i));
    }
    for (int i = 0; i < resp->q_ns_w_size(); ++i) {
      out.q_ns.emplace_back(resp->q_ns_w(i), resp->q_ns_x(i), resp->q_ns_y(i), resp->q_ns_z(i));
    }
    out.warnings.assign(resp->warnings().begin(), resp->warnings().end());
    if (out.q_ni.size() != n || (with_q && out.q_ns.size() != n)) {
      return absl::DataLossError("ConvertReference answered with the wrong number of rows");
    }
    return out;
  };
}

absl::Status SessionsCommand(const std::string& server, const ClientOptions& connection, const std::string& action,
                             const std::string& id) {
  StarrefClient client(server, connection);
  if (action == "list") {
    std::string token;
    do {
      absl::StatusOr<v1::ListSessionsResponse> page = client.ListSessions(token, 100);
      RETURN_IF_ERROR(Remote("ListSessions", page.status()));
      for (const v1::Session& s : page->sessions()) std::printf("%s\n", SessionLine(s).c_str());
      token = page->next_page_token();
    } while (!token.empty());
    return absl::OkStatus();
  }
  if (id.empty()) return absl::InvalidArgumentError(absl::StrFormat("sessions %s needs a session id", action));
  if (action == "get") {
    absl::StatusOr<v1::Session> s = client.GetSession(id);
    RETURN_IF_ERROR(Remote("GetSession", s.status()));
    std::printf("%s\n", SessionLine(*s).c_str());
    return absl::OkStatus();
  }
  if (action == "delete") {
    absl::StatusOr<v1::Session> s = client.GetSession(id);
    RETURN_IF_ERROR(Remote("GetSession", s.status()));
    RETURN_IF_ERROR(Remote("DeleteSession", client.DeleteSession(id)));
    std::printf("%s\n", SessionLine(*s).c_str());
    return absl::OkStatus();
  }
  return absl::InvalidArgumentError(absl::StrFormat("sessions \"%s\"; must be list, get ID or delete ID", action));
}

absl::StatusOr<v1::AssessmentSummary> SummaryCommand(const std::string& server, const ClientOptions& connection,
                                                     const std::string& id) {
  if (id.empty()) return absl::InvalidArgumentError("--session is required");
  StarrefClient client(server, connection);
  absl::StatusOr<v1::AssessmentSummary> summary = client.GetSummary(id);
  RETURN_IF_ERROR(Remote("GetSummary", summary.status()));
  std::printf("%s\n", SummaryJson(*summary).c_str());
  return summary;
}

absl::Status ErrorsCommand(const std::string& server, const ClientOptions& connection, const std::string& id,
                           const std::string& out_path) {
  if (id.empty()) return absl::InvalidArgumentError("--session is required");
  if (out_path.empty()) return absl::InvalidArgumentError("--out is required");
  StarrefClient client(server, connection);
  absl::StatusOr<v1::Session> session = client.GetSession(id);
  RETURN_IF_ERROR(Remote("GetSession", session.status()));
  ASSIGN_OR_RETURN(const TimeScale scale, TimeScaleFromProto(session->config().time_scale(), "time_scale"));
  std::ofstream out(out_path);
  if (!out) return absl::PermissionDeniedError(absl::StrFormat("%s: cannot write", out_path));
  out << TimeScaleComment(scale) << '\n' << kAttitudeErrorCsvHeader << '\n';
  absl::Status page_status;
  RETURN_IF_ERROR(Remote("ListAttitudeErrors", client.ListAttitudeErrors(id, [&](const v1::AttitudeErrorColumns& c) {
    for (int i = 0; i < c.time_ns_size(); ++i) {
      EpochError e;
      absl::StatusOr<TaiTime> t = ToTai(scale, c.time_ns(i), nullptr);
      e.t_ns = t.ok() ? t->ns : c.time_ns(i);
      e.before = {c.before_roll_deg(i) * kDegToRad, c.before_pitch_deg(i) * kDegToRad, c.before_yaw_deg(i) * kDegToRad};
      e.after = {c.after_roll_deg(i) * kDegToRad, c.after_pitch_deg(i) * kDegToRad, c.after_yaw_deg(i) * kDegToRad};
      e.rotation_before = Eigen::Vector3d(c.before_rx_deg(i), c.before_ry_deg(i), c.before_rz_deg(i)) * kDegToRad;
      e.rotation_after = Eigen::Vector3d(c.after_rx_deg(i), c.after_ry_deg(i), c.after_rz_deg(i)) * kDegToRad;
      e.outlier = c.outlier(i);
      out << AttitudeErrorCsvRow(e, scale) << '\n';
    }
  })));
  if (!out) return absl::DataLossError(absl::StrFormat("%s: write failed", out_path));
  return absl::OkStatus();
}

absl::Status HealthCommand(const std::string& server, const ClientOptions& connection, const std::string& service) {
  StarrefClient client(server, connection);
  absl::StatusOr<std::string> status = client.CheckHealth(service);
  if (!status.ok()) return Remote("Check", status.status());
  std::printf("%s\n", status->c_str());
  if (*status != "SERVING") {
    return absl::UnavailableError(absl::StrFormat("%s%s is %s", server, service.empty() ? "" : " " + service, *status));
  }
  return absl::OkStatus();
}

}  // namespace starref
