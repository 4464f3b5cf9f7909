#include "core/frames.h"

#include <cmath>
#include <mutex>
#include <tuple>
#include <vector>

#include "GeographicLib/Geocentric.hpp"
#include "absl/container/flat_hash_map.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/checks.h"
#include "core/rotation.h"
#include "core/samples.h"
#include "core/status_macros.h"
#include "core/units.h"
#include "erfa.h"

namespace starref {
namespace {

constexpr double kJ2000 = 2451545.0;

Eigen::Quaterniond QuaternionFromErfa(const double r[3][3]) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = r[i][j];
  return Eigen::Quaterniond(m);
}

// ERFA's eraRz(a) is a rotation of the coordinate frame by +a: the active rotation by −a.
Eigen::Quaterniond ErfaRz(double a) { return {std::cos(a / 2), 0, 0, -std::sin(a / 2)}; }
Eigen::Quaterniond ErfaRy(double a) { return {std::cos(a / 2), 0, -std::sin(a / 2), 0}; }
Eigen::Quaterniond ErfaRx(double a) { return {std::cos(a / 2), -std::sin(a / 2), 0, 0}; }

// eraPom00(xp, yp, sp) = Rx(−yp) · Ry(−xp) · Rz(sp) in ERFA's sense, as a quaternion.
Eigen::Quaterniond PolarMotion(double xp, double yp, double sp) { return ErfaRx(-yp) * ErfaRy(-xp) * ErfaRz(sp); }

double DaysSinceJ2000(const JulianDate& jd) { return (jd.jd1 - kJ2000) + jd.jd2; }

}  // namespace

absl::StatusOr<FrameModel> ParseFrameModel(absl::string_view name) {
  const std::string lower = absl::AsciiStrToLower(name);
  if (lower == "paper") return FrameModel::kPaper;
  if (lower == "iau2006") return FrameModel::kIau2006;
  return absl::InvalidArgumentError(absl::StrFormat("frame model = \"%s\"; must be iau2006 or paper", name));
}

absl::string_view FrameModelName(FrameModel model) { return model == FrameModel::kPaper ? "paper" : "iau2006"; }

absl::StatusOr<GeodeticPosition> GeodeticFromDegrees(double lat_deg, double lon_deg, double alt_m,
                                                     absl::string_view field) {
  absl::StatusOr<GeodeticPosition> p = PositionFromDegrees(lat_deg, lon_deg, alt_m);
  if (!p.ok()) return absl::Status(p.status().code(), absl::StrCat(field, ".", p.status().message()));
  return p;
}

Eigen::Quaterniond QGcrsJ2000() {
  double rb[3][3], rp[3][3], rbp[3][3];
  eraBp06(kJ2000, 0.0, rb, rp, rbp);  // rb maps GCRS vectors to J2000 mean ones: C_GCRS^J2000
  return QuaternionFromErfa(rb).conjugate();
}

Eigen::Quaterniond Qne(const GeodeticPosition& position) {
  // GeographicLib's M is row-major and maps local ENU to geocentric: v_e = M · v_enu. Its columns
  // are E, N, U in Earth coordinates; C_n^e has columns N, E, D = M₁, M₀, −M₂.
  thread_local std::vector<double> m(9);
  double x, y, z;
  GeographicLib::Geocentric::WGS84().Forward(position.lat_rad * kRadToDeg, position.lon_rad * kRadToDeg, 0.0, x, y, z,
                                             m);
  Eigen::Matrix3d c_en;  // C_e^n: rows are N, E, D in Earth coordinates
  for (int j = 0; j < 3; ++j) {
    c_en(0, j) = m[3 * j + 1];
    c_en(1, j) = m[3 * j + 0];
    c_en(2, j) = -m[3 * j + 2];
  }
  return Eigen::Quaterniond(c_en);
}

Eigen::Vector3d EcefPosition(const GeodeticPosition& position) {
  double x, y, z;
  GeographicLib::Geocentric::WGS84().Forward(position.lat_rad * kRadToDeg, position.lon_rad * kRadToDeg, position.alt_m,
                                             x, y, z);
  return {x, y, z};
}

Eigen::Quaterniond QeiDirect(FrameModel model, TaiTime t, const EarthOrientation& eo) {
  const JulianDate tt = TtJulianDate(t);
  const JulianDate ut1 = Ut1JulianDate(t, eo.ut1_minus_tai_s);
  double r[3][3];
  if (model == FrameModel::kIau2006) {
    eraC2t06a(tt.jd1, tt.jd2, ut1.jd1, ut1.jd2, eo.xp_rad, eo.yp_rad, r);
  } else {
    eraPnm00b(tt.jd1, tt.jd2, r);
    eraRz(eraGst00b(ut1.jd1, ut1.jd2), r);
  }
  return QuaternionFromErfa(r);
}

namespace {

struct CelestialNode {
  std::array<double, 4> q{};  // w, x, y, z
  double gast_minus_era = 0;
};

CelestialNode ComputeCelestialNode(FrameModel model, double jd2) {
  CelestialNode node;
  double r[3][3];
  if (model == FrameModel::kIau2006) {
    eraC2i06a(kJ2000, jd2, r);
  } else {
    eraPnm00b(kJ2000, jd2, r);
    node.gast_minus_era = WrapPi(eraGst00b(kJ2000, jd2) - eraEra00(kJ2000, jd2));
  }
  const Eigen::Quaterniond q = Canonical(QuaternionFromErfa(r));
  node.q = {q.w(), q.x(), q.y(), q.z()};
  return node;
}

// A node depends only on (model, grid step, index), and every session flying at the same time
// needs the same few: one IAU 2006/2000A node costs about 0.1 ms, and hundreds of sessions
// starting together would each compute their own. Computed once per process, outside the lock
// (two threads may both compute one: the same value). Bounded: 4,096 nodes are 170 days of the
// default grid; past that the memo starts again.
CelestialNode SharedCelestialNode(FrameModel model, double step_days, int64_t index) {
  struct Memo {
    std::mutex mu;
    absl::flat_hash_map<std::tuple<FrameModel, double, int64_t>, CelestialNode> nodes;
  };
  static Memo& memo = *new Memo;  // never destroyed: converters may run while the process exits
  const auto key = std::make_tuple(model, step_days, index);
  {
    std::lock_guard<std::mutex> lock(memo.mu);
    if (auto it = memo.nodes.find(key); it != memo.nodes.end()) return it->second;
  }
  const CelestialNode node = ComputeCelestialNode(model, static_cast<double>(index) * step_days);
  std::lock_guard<std::mutex> lock(memo.mu);
  if (memo.nodes.size() >= 4096) memo.nodes.clear();
  memo.nodes.emplace(key, node);
  return node;
}

}  // namespace

ReferenceConverter::ReferenceConverter(FrameModel model, AberrationTerms aberration, double grid_step_s)
    : model_(model), aberration_(aberration), grid_step_days_(grid_step_s / kSecondsPerDay) {}

const ReferenceConverter::Node& ReferenceConverter::NodeAt(int64_t index) {
  Node& node = cache_[static_cast<size_t>(((index % kCacheSlots) + kCacheSlots) % kCacheSlots)];
  if (node.index == index) return node;
  const CelestialNode shared = SharedCelestialNode(model_, grid_step_days_, index);
  node.q = shared.q;
  node.gast_minus_era = shared.gast_minus_era;
  node.index = index;
  return node;
}

int64_t ReferenceConverter::Stencil(const JulianDate& jd, std::array<double, 4>* w) const {
  const double x = DaysSinceJ2000(jd) / grid_step_days_;
  const double k = std::floor(x);
  const double u = x - k;
  (*w)[0] = -u * (u - 1) * (u - 2) / 6;
  (*w)[1] = (u + 1) * (u - 1) * (u - 2) / 2;
  (*w)[2] = -(u + 1) * u * (u - 2) / 2;
  (*w)[3] = (u + 1) * u * (u - 1) / 6;
  return static_cast<int64_t>(k) - 1;
}

Eigen::Quaterniond ReferenceConverter::CelestialAt(const JulianDate& tt) {
  std::array<double, 4> w;
  const int64_t first = Stencil(tt, &w);
  Eigen::Vector4d sum = Eigen::Vector4d::Zero();
  for (int j = 0; j < 4; ++j) {
    const Node& n = NodeAt(first + j);
    sum += w[j] * Eigen::Vector4d(n.q[0], n.q[1], n.q[2], n.q[3]);
  }
  return Eigen::Quaterniond(sum[0], sum[1], sum[2], sum[3]).normalized();
}

double ReferenceConverter::GastMinusEraAt(const JulianDate& ut1) {
  std::array<double, 4> w;
  const int64_t first = Stencil(ut1, &w);
  double sum = 0;
  for (int j = 0; j < 4; ++j) sum += w[j] * NodeAt(first + j).gast_minus_era;
  return sum;
}

Eigen::Quaterniond ReferenceConverter::Qei(TaiTime t, const EarthOrientation& eo) {
  const JulianDate tt = TtJulianDate(t);
  const JulianDate ut1 = Ut1JulianDate(t, eo.ut1_minus_tai_s);
  const double era = eraEra00(ut1.jd1, ut1.jd2);
  const Eigen::Quaterniond celestial = CelestialAt(tt);
  if (model_ == FrameModel::kIau2006) {
    const double sp = eraSp00(tt.jd1, tt.jd2);
    return PolarMotion(eo.xp_rad, eo.yp_rad, sp) * ErfaRz(era) * celestial;
  }
  return ErfaRz(era + GastMinusEraAt(ut1)) * celestial;
}

Eigen::Quaterniond ReferenceConverter::Qni(TaiTime t, const GeodeticPosition& position, const EarthOrientation& eo) {
  return Qne(position) * Qei(t, eo);
}

Eigen::Quaterniond ReferenceConverter::Qns(TaiTime t, const GeodeticPosition& position, const EarthOrientation& eo,
                                           const Eigen::Quaterniond& q_is, const Eigen::Vector3d& velocity_ned_mps,
                                           double* aberration_rad, Warnings* warnings) {
  const Eigen::Quaterniond q_ei = Qei(t, eo);
  const Eigen::Quaterniond q_ne = Qne(position);
  Eigen::Quaterniond q_is_true = q_is;
  if (aberration_.any()) {
    ObserverMotion motion = EarthMotion(t, aberration_.annual, warnings);
    Eigen::Vector3d velocity_ecef = Eigen::Vector3d::Zero();
    if (aberration_.diurnal) velocity_ecef += DiurnalVelocityEcef(EcefPosition(position));
    if (aberration_.vehicle) velocity_ecef += q_ne.conjugate() * velocity_ned_mps;
    AddEarthFixedVelocity(velocity_ecef, q_ei, &motion);
    q_is_true = CorrectStellarAberration(q_is, motion);
  }
  if (aberration_rad != nullptr) *aberration_rad = AngleBetween(q_is_true, q_is);
  return q_ne * q_ei * q_is_true;
}

}  // namespace starref
