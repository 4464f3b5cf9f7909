// input_conventions.h — how a file's attitude columns were written, when not as design §2 says.
//
// The API's columns keep one meaning (q_is and q_n'g, Hamilton, scalar first; Z-Y-X Euler angles
// in degrees of the body's forward-right-down axes in north-east-down); a file written another
// way is turned into that meaning where it is read, by the exact maths below, and the session
// records what was applied (design §9, input conventions).
//
// Tracker, the four columns qw, qx, qy, qz as [c0, c1, c2, c3]:
//   order xyzw   the scalar is last: q = (c3, c0, c1, c2);
//   frame q_si   the inverse was written: q_is = q*.
// INS quaternion columns likewise (order, then frame q_gn: q_n'g = q*), and Euler columns:
//   unit rad     every angle times 180/π;
//   heading enu  the yaw column counts counter-clockwise from east: yaw_NED = 90° − yaw (roll and
//                pitch as given);
//   frame enu    the whole attitude is of the body's right-forward-up axes in east-north-up:
//                C_frd^ned = T · C_rfu^enu · T with T = [[0,1,0],[1,0,0],[0,0,−1]], the rotation of
//                180° about (1, 1, 0)/√2 that swaps the first two axes and flips the third, so
//                q_n'g = q_T ⊗ q ⊗ q_T* (Euler columns: q from them as Z-Y-X first).
// A JPL quaternion is the order xyzw and the inverse together.
#ifndef STARREF_CORE_INPUT_CONVENTIONS_H_
#define STARREF_CORE_INPUT_CONVENTIONS_H_

#include <array>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace starref {

struct InputConventions {
  bool ihdst_inverse = false;       // --ihdst-quaternion-frame q_si
  bool ihdst_scalar_last = false;   // --ihdst-quaternion-order xyzw
  bool ins_inverse = false;         // --ins-quaternion-frame q_gn
  bool ins_scalar_last = false;     // --ins-quaternion-order xyzw
  bool ins_heading_enu = false;     // --ins-heading enu
  bool ins_radians = false;         // --ins-angle-unit rad
  bool ins_frame_enu = false;       // --ins-frame enu
  bool IsDefault() const;
  bool operator==(const InputConventions&) const = default;
};

// Refuses combinations with no meaning (a heading counted from east inside an ENU frame).
absl::Status ValidateInputConventions(const InputConventions& c);

// The tracker's q_is [w, x, y, z] from the columns qw, qx, qy, qz as written.
std::array<double, 4> TrackerQuaternionFromColumns(const InputConventions& c, const std::array<double, 4>& columns);
// The INS's q_n'g [w, x, y, z] from its quaternion columns as written.
std::array<double, 4> InsQuaternionFromColumns(const InputConventions& c, const std::array<double, 4>& columns);
// The INS's roll, pitch, yaw in degrees (design §2) from its Euler columns as written.
std::array<double, 3> InsEulerFromColumns(const InputConventions& c, const std::array<double, 3>& columns);

// The inverses: the columns as written, from what the readers made of them in `c`. With these a
// sample read in one set of conventions is read again in another (the diagnosis's trials).
std::array<double, 4> TrackerColumnsFromQuaternion(const InputConventions& c, const std::array<double, 4>& q_is);
std::array<double, 4> InsColumnsFromQuaternion(const InputConventions& c, const std::array<double, 4>& q_ng);
std::array<double, 3> InsColumnsFromEuler(const InputConventions& c, const std::array<double, 3>& euler_deg);

// The command-line options that state `c` where it differs from `from` ("--ihdst-quaternion-frame
// q_si --ins-heading enu"): empty for the defaults, or for a reading the same as `from`.
std::string InputConventionFlags(const InputConventions& c, const InputConventions& from = {});

// One option's text value, as the command line takes it, into `c`: `name` is the option without
// its dashes ("ins-heading"). InvalidArgument names the option, the value and the choices.
absl::Status SetInputConvention(absl::string_view name, absl::string_view value, InputConventions* c);

}  // namespace starref

#endif  // STARREF_CORE_INPUT_CONVENTIONS_H_
