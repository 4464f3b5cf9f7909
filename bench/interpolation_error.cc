// interpolation_error — the largest angle between the interpolated chain (ReferenceConverter) and
// ERFA's direct chain (QeiDirect) over 24 h of 25 Hz samples, for both models (design §4: ≤ 1 µas).
//
//   interpolation_error [STRIDE]   # every STRIDE-th sample (default 1: all 2,160,000 a model)
#include <cstdio>
#include <cstdlib>

#include "core/frames.h"
#include "core/rotation.h"
#include "core/units.h"

int main(int argc, char** argv) {
  using namespace starref;
  const int64_t stride = argc > 1 ? std::max(1L, std::atol(argv[1])) : 1;
  const int64_t start = (58715 - kMjdTaiEpoch) * kNanosPerDay;  // 2019-08-20T00:00 TAI
  const int64_t samples = 24 * 3600 * 25;
  const EarthOrientation eo{-37.16, 0.2 * kArcsecToRad, 0.3 * kArcsecToRad};
  bool ok = true;
  for (FrameModel model : {FrameModel::kIau2006, FrameModel::kPaper}) {
    ReferenceConverter converter(model);
    double worst = 0;
    int64_t worst_at = 0, compared = 0;
    for (int64_t i = 0; i < samples; i += stride, ++compared) {
      const TaiTime t{start + i * 40'000'000};
      const double angle = AngleBetween(converter.Qei(t, eo), QeiDirect(model, t, eo));
      if (angle > worst) {
        worst = angle;
        worst_at = i;
      }
    }
    const double uas = worst * kRadToMicroarcsec;
    std::printf("%-8s %lld samples over 24 h at 25 Hz: max error %.5f uas (sample %lld)%s\n",
                std::string(FrameModelName(model)).c_str(), static_cast<long long>(compared), uas,
                static_cast<long long>(worst_at), uas <= 1.0 ? "" : "  EXCEEDS 1 uas");
    ok = ok && uas <= 1.0;
  }
  return ok ? 0 : 1;
}
