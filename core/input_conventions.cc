#include "core/input_conventions.h"

#include <cmath>
#include <vector>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/rotation.h"
#include "core/units.h"

namespace starref {
namespace {

std::array<double, 4> Reordered(bool scalar_last, const std::array<double, 4>& c) {
  return scalar_last ? std::array<double, 4>{c[3], c[0], c[1], c[2]} : c;
}

std::array<double, 4> Inverted(bool inverse, const std::array<double, 4>& q) {
  return inverse ? std::array<double, 4>{q[0], -q[1], -q[2], -q[3]} : q;
}

// q_T ⊗ q ⊗ q_T*: from (right-forward-up in east-north-up) to (forward-right-down in north-east-down).
Eigen::Quaterniond FromEnuFrame(const Eigen::Quaterniond& q) {
  const double h = std::sqrt(0.5);
  const Eigen::Quaterniond t(0, h, h, 0);
  return t * q * t.conjugate();
}

struct Choice {
  const char* option;
  const char* default_value;
  const char* other_value;
  bool InputConventions::*field;
};
constexpr Choice kChoices[] = {
    {"ihdst-quaternion-frame", "q_is", "q_si", &InputConventions::ihdst_inverse},
    {"ihdst-quaternion-order", "wxyz", "xyzw", &InputConventions::ihdst_scalar_last},
    {"ins-quaternion-frame", "q_ng", "q_gn", &InputConventions::ins_inverse},
    {"ins-quaternion-order", "wxyz", "xyzw", &InputConventions::ins_scalar_last},
    {"ins-heading", "ned", "enu", &InputConventions::ins_heading_enu},
    {"ins-angle-unit", "deg", "rad", &InputConventions::ins_radians},
    {"ins-frame", "ned", "enu", &InputConventions::ins_frame_enu},
};

}  // namespace

bool InputConventions::IsDefault() const { return *this == InputConventions{}; }

absl::Status ValidateInputConventions(const InputConventions& c) {
  if (c.ins_heading_enu && c.ins_frame_enu) {
    return absl::InvalidArgumentError(
        "--ins-heading enu and --ins-frame enu together: --ins-frame enu already takes the yaw as an ENU frame's "
        "(counter-clockwise from east); give one of them");
  }
  return absl::OkStatus();
}

std::array<double, 4> TrackerQuaternionFromColumns(const InputConventions& c, const std::array<double, 4>& columns) {
  return Inverted(c.ihdst_inverse, Reordered(c.ihdst_scalar_last, columns));
}

std::array<double, 4> InsQuaternionFromColumns(const InputConventions& c, const std::array<double, 4>& columns) {
  std::array<double, 4> q = Inverted(c.ins_inverse, Reordered(c.ins_scalar_last, columns));
  if (!c.ins_frame_enu) return q;
  // The norm is the file's (checked later against the decimals printed): rotate without normalising.
  const Eigen::Quaterniond r = FromEnuFrame(Eigen::Quaterniond(q[0], q[1], q[2], q[3]));
  return {r.w(), r.x(), r.y(), r.z()};
}

std::array<double, 3> InsEulerFromColumns(const InputConventions& c, const std::array<double, 3>& columns) {
  std::array<double, 3> e = columns;
  if (c.ins_radians) {
    for (double& a : e) a *= kRadToDeg;
  }
  if (c.ins_heading_enu) e[2] = 90 - e[2];
  if (c.ins_frame_enu && std::isfinite(e[0]) && std::isfinite(e[1]) && std::isfinite(e[2]) && std::abs(e[1]) <= 90) {
    const EulerZyx n = EulerFromQuaternion(
        FromEnuFrame(QuaternionFromEuler({e[0] * kDegToRad, e[1] * kDegToRad, e[2] * kDegToRad})));
    e = {n.roll * kRadToDeg, n.pitch * kRadToDeg, n.yaw * kRadToDeg};
  }
  return e;
}

std::array<double, 4> TrackerColumnsFromQuaternion(const InputConventions& c, const std::array<double, 4>& q) {
  const std::array<double, 4> p = Inverted(c.ihdst_inverse, q);
  return c.ihdst_scalar_last ? std::array<double, 4>{p[1], p[2], p[3], p[0]} : p;
}

std::array<double, 4> InsColumnsFromQuaternion(const InputConventions& c, const std::array<double, 4>& q) {
  std::array<double, 4> p = q;
  if (c.ins_frame_enu) {  // its own inverse: q_T ⊗ q_T = −1
    const Eigen::Quaterniond r = FromEnuFrame(Eigen::Quaterniond(q[0], q[1], q[2], q[3]));
    p = {r.w(), r.x(), r.y(), r.z()};
  }
  p = Inverted(c.ins_inverse, p);
  return c.ins_scalar_last ? std::array<double, 4>{p[1], p[2], p[3], p[0]} : p;
}

std::array<double, 3> InsColumnsFromEuler(const InputConventions& c, const std::array<double, 3>& euler_deg) {
  std::array<double, 3> e = euler_deg;
  if (c.ins_frame_enu) {
    const EulerZyx n = EulerFromQuaternion(
        FromEnuFrame(QuaternionFromEuler({e[0] * kDegToRad, e[1] * kDegToRad, e[2] * kDegToRad})));
    e = {n.roll * kRadToDeg, n.pitch * kRadToDeg, n.yaw * kRadToDeg};
  }
  if (c.ins_heading_enu) e[2] = 90 - e[2];
  if (c.ins_radians) {
    for (double& a : e) a *= kDegToRad;
  }
  return e;
}

std::string InputConventionFlags(const InputConventions& c, const InputConventions& from) {
  std::vector<std::string> flags;
  for (const Choice& k : kChoices) {
    if (c.*k.field != from.*k.field) {
      flags.push_back(absl::StrCat("--", k.option, " ", c.*k.field ? k.other_value : k.default_value));
    }
  }
  return absl::StrJoin(flags, " ");
}

absl::Status SetInputConvention(absl::string_view name, absl::string_view value, InputConventions* c) {
  for (const Choice& k : kChoices) {
    if (name != k.option) continue;
    if (value == k.default_value || value == k.other_value) {
      c->*k.field = value == k.other_value;
      return absl::OkStatus();
    }
    return absl::InvalidArgumentError(absl::StrFormat("--%s = \"%s\"; must be %s (the default) or %s", k.option,
                                                      value, k.default_value, k.other_value));
  }
  return absl::InvalidArgumentError(absl::StrFormat("no input convention named \"%s\"", name));
}

}  // namespace starref
