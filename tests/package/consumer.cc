// A program outside the tree, on the installed headers and libraries: prints the angle between
// two attitudes (degrees), the version, and the columns of a CSV read by the formats library.
#include <cmath>
#include <cstdio>
#include <sstream>

#include <starref/core/rotation.h>
#include <starref/core/version.h>
#include <starref/formats/csv_reader.h>

int main() {
  const Eigen::Quaterniond identity = Eigen::Quaterniond::Identity();
  // 30° about z, written out by hand: (cos 15°, 0, 0, sin 15°).
  const Eigen::Quaterniond yawed(std::cos(M_PI / 12), 0, 0, std::sin(M_PI / 12));
  std::printf("angle_deg %.12f\n", starref::AngleBetween(identity, yawed) * 180 / M_PI);
  std::printf("version %s\n", starref::kVersion);
  std::istringstream csv("time,qw\n2026-12-17T00:00:00,1\n");
  auto reader = starref::CsvReader::Open(&csv, "inline.csv");
  if (!reader.ok()) return 1;
  std::printf("has_qw %d\n", reader->Column("qw").has_value() ? 1 : 0);
  return 0;
}
