// The input conventions' maths (core/input_conventions.h) against rotation matrices built here,
// the re-reading a diagnosis trial does, and the frozen-run finder.
#include "core/diagnosis.h"

#include <cmath>

#include "Eigen/Geometry"
#include "gtest/gtest.h"
#include "core/input_conventions.h"
#include "core/rotation.h"
#include "core/units.h"

namespace starref {
namespace {

Eigen::Quaterniond Q(const std::array<double, 4>& q) { return Eigen::Quaterniond(q[0], q[1], q[2], q[3]); }

// The angle between two rotations, radians, whatever the quaternions' signs.
double Apart(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) { return AngleBetween(a, b); }

InputConventions Every(int bits) {
  InputConventions c;
  c.ihdst_inverse = bits & 1;
  c.ihdst_scalar_last = bits & 2;
  c.ins_inverse = bits & 4;
  c.ins_scalar_last = bits & 8;
  c.ins_heading_enu = bits & 16;
  c.ins_radians = bits & 32;
  c.ins_frame_enu = bits & 64;
  return c;
}

TEST(InputConventions, TrackerInverseAndOrderAreTheWrittenComponentsRearranged) {
  const std::array<double, 4> columns = {0.1, 0.2, 0.3, std::sqrt(1 - 0.14)};
  InputConventions c;
  c.ihdst_inverse = true;
  EXPECT_EQ(TrackerQuaternionFromColumns(c, columns), (std::array<double, 4>{0.1, -0.2, -0.3, -columns[3]}));
  c = {};
  c.ihdst_scalar_last = true;
  EXPECT_EQ(TrackerQuaternionFromColumns(c, columns), (std::array<double, 4>{columns[3], 0.1, 0.2, 0.3}));
  // JPL: scalar last and the inverse rotation.
  c.ihdst_inverse = true;
  EXPECT_EQ(TrackerQuaternionFromColumns(c, columns), (std::array<double, 4>{columns[3], -0.1, -0.2, -0.3}));
}

TEST(InputConventions, EnuHeadingRadiansAndEnuFrame) {
  InputConventions c;
  c.ins_heading_enu = true;
  // Counter-clockwise from east 30° is 60° clockwise from north.
  EXPECT_DOUBLE_EQ(InsEulerFromColumns(c, {1, 2, 30})[2], 60);
  EXPECT_DOUBLE_EQ(InsEulerFromColumns(c, {1, 2, 30})[0], 1);
  c = {};
  c.ins_radians = true;
  const std::array<double, 3> e = InsEulerFromColumns(c, {0.1, -0.2, 1});
  EXPECT_NEAR(e[2], 57.29577951308232, 1e-12);
  EXPECT_NEAR(e[1], -11.459155902616464, 1e-12);
  // ENU frame: the matrix T swaps the first two axes and flips the third. A body facing north,
  // level (identity in ENU with right-forward-up axes) is identity in NED; a yaw of +90° about up
  // (forward turned to the west) is a heading of −90°.
  c = {};
  c.ins_frame_enu = true;
  Eigen::Matrix3d t;
  t << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  for (const double yaw_enu_deg : {0.0, 90.0, 33.0}) {
    const Eigen::Matrix3d c_enu = Eigen::AngleAxisd(yaw_enu_deg * kDegToRad, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                                  Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    const Eigen::Quaterniond q_enu(c_enu);
    const std::array<double, 4> got = InsQuaternionFromColumns(c, {q_enu.w(), q_enu.x(), q_enu.y(), q_enu.z()});
    EXPECT_LT(Apart(Q(got), Eigen::Quaterniond(Eigen::Matrix3d(t * c_enu * t))), 1e-12) << yaw_enu_deg;
  }
  const std::array<double, 4> level = InsQuaternionFromColumns(c, {std::sqrt(0.5), 0, 0, std::sqrt(0.5)});
  EXPECT_NEAR(EulerFromQuaternion(Q(level)).yaw * kRadToDeg, -90, 1e-9);
}

TEST(InputConventions, EveryReadingIsUndoneByItsInverse) {
  const std::array<double, 4> q = {0.5, -0.5, 0.5, 0.5};
  const std::array<double, 3> euler = {0.1, -0.2, 1.3};  // a valid attitude in degrees and in radians
  for (int bits = 0; bits < 128; ++bits) {
    const InputConventions c = Every(bits);
    if (!ValidateInputConventions(c).ok()) continue;
    const std::array<double, 4> t = TrackerColumnsFromQuaternion(c, TrackerQuaternionFromColumns(c, q));
    const std::array<double, 4> i = InsColumnsFromQuaternion(c, InsQuaternionFromColumns(c, q));
    const std::array<double, 3> e = InsColumnsFromEuler(c, InsEulerFromColumns(c, euler));
    for (int k = 0; k < 4; ++k) {
      EXPECT_NEAR(t[k], q[k], 1e-15) << InputConventionFlags(c);
      EXPECT_NEAR(i[k], q[k], 1e-15) << InputConventionFlags(c);
    }
    // Through Euler angles, the same rotation (the angles themselves may wrap).
    const auto rot = [](const std::array<double, 3>& a) {
      return QuaternionFromEuler({a[0] * kDegToRad, a[1] * kDegToRad, a[2] * kDegToRad});
    };
    // Columns in radians are angles in degrees times π/180: compare the rotations they stand for.
    const double f = c.ins_radians ? kRadToDeg : 1;
    EXPECT_LT(Apart(rot({e[0] * f, e[1] * f, e[2] * f}), rot({euler[0] * f, euler[1] * f, euler[2] * f})), 1e-12)
        << InputConventionFlags(c);
  }
}

TEST(InputConventions, OptionsAreParsedAndNamed) {
  InputConventions c;
  ASSERT_TRUE(SetInputConvention("ihdst-quaternion-frame", "q_si", &c).ok());
  ASSERT_TRUE(SetInputConvention("ins-heading", "enu", &c).ok());
  EXPECT_EQ(InputConventionFlags(c), "--ihdst-quaternion-frame q_si --ins-heading enu");
  // Against a reading: what changes, back to a default named too.
  InputConventions other = c;
  other.ins_heading_enu = false;
  other.ins_radians = true;
  EXPECT_EQ(InputConventionFlags(other, c), "--ins-heading ned --ins-angle-unit rad");
  const absl::Status bad = SetInputConvention("ins-angle-unit", "radians", &c);
  EXPECT_EQ(bad.message(), "--ins-angle-unit = \"radians\"; must be deg (the default) or rad");
  c = {};
  c.ins_heading_enu = c.ins_frame_enu = true;
  EXPECT_FALSE(ValidateInputConventions(c).ok());
}

TEST(ReadAgain, ASampleReadAsWrittenWrongIsReadRightByTheTrial) {
  const Eigen::Quaterniond truth = QuaternionFromEuler({0.3, -0.2, 2.0});
  // Written as q_si, read as q_is.
  const IhdstSample as_read{.t = TaiTime{1}, .q_is = truth.conjugate(), .valid = true};
  InputHypothesis h;
  h.conventions.ihdst_inverse = true;
  EXPECT_LT(Apart(ReadAgain(h, {}, as_read).q_is, truth), 1e-14);
  // An INS yaw written ENU (90° − heading) and in radians, read as degrees NED.
  const double roll = 2, pitch = -3, heading = 200;
  const double yaw_written = (90 - heading) * kDegToRad;  // radians, counter-clockwise from east
  InsSample ins{.t = TaiTime{1},
                .q_ng = QuaternionFromEuler({roll * kDegToRad * kDegToRad, pitch * kDegToRad * kDegToRad,
                                             yaw_written * kDegToRad}),
                .position = {0.6, 0.3, 100}};
  InputHypothesis enu_rad;
  enu_rad.conventions.ins_heading_enu = enu_rad.conventions.ins_radians = true;
  const InsSample again = ReadAgain(enu_rad, {}, true, ins);
  EXPECT_LT(Apart(again.q_ng, QuaternionFromEuler({roll * kDegToRad, pitch * kDegToRad, heading * kDegToRad})),
            1e-12);
  InputHypothesis swap;
  swap.conventions = {};
  swap.swap_lat_lon = true;
  EXPECT_DOUBLE_EQ(ReadAgain(swap, {}, true, ins).position.lat_rad, 0.3);
}

TEST(FrozenRunFinder, FindsRunsOfAtLeastTwoSecondsAndTenSamples) {
  FrozenRunFinder f;
  int64_t t = 1'000'000'000'000;
  const auto add = [&](double v, int n) {
    for (int i = 0; i < n; ++i, t += 10'000'000) f.Add(TaiTime{t}, {v, 0, 0, 0, 0, 0, 0});
  };
  for (int i = 0; i < 100; ++i) add(i, 1);  // moving: each value new
  const int64_t frozen_from = t;
  add(-1, 301);                              // 3 s of one repeated row (300 repeats)
  for (int i = 0; i < 100; ++i) add(1000 + i, 1);
  add(-2, 150);                              // 1.5 s: too short for a frozen logger
  add(5, 1);
  f.Finish();
  ASSERT_EQ(f.runs().size(), 1u);
  EXPECT_EQ(f.runs()[0].start.ns, frozen_from);
  EXPECT_EQ(f.runs()[0].end.ns, frozen_from + int64_t{300} * 10'000'000);
  EXPECT_EQ(f.runs()[0].samples, 301);
}

}  // namespace
}  // namespace starref
