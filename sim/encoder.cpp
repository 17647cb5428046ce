#include "sim/encoder.h"

#include <cmath>
#include <numbers>

#include "protocol/result.h"

namespace tvs::sim {
namespace {

// Floor division toward −∞ for a positive divisor.
int64_t FloorDiv(int64_t a, int64_t b) {
  const int64_t q = a / b;
  return (a % b != 0 && a < 0) ? q - 1 : q;
}

// floor() for |u| < 2^63 without the libm call std::floor is at -O2 on baseline x86-64 (no
// SSE4.1 roundsd). Truncation rounds toward zero; step down once for negative non-integers.
int64_t FloorToInt64(double u) {
  const auto t = static_cast<int64_t>(u);
  return static_cast<double>(t) > u ? t - 1 : t;
}

}  // namespace

Encoder::Encoder() : Encoder(Params{}) {}

Encoder::Encoder(const Params& params, double angle_rad)
    : params_(params),
      counts_per_rad_(4 * params.lines_per_rev / (2.0 * std::numbers::pi)),
      noise_free_(params.noise_std_counts <= 0.0),
      rng_(params.noise_seed) {
  GW_CHECK(params_.lines_per_rev > 0);
  GW_CHECK(params_.index_count >= 0 && params_.index_count < counts_per_rev());
  Reset(angle_rad);
}

int64_t Encoder::CountsAt(double angle_rad) const {
  // counts_per_rad_ is this very quotient, computed once (it was a division per count change).
  return FloorToInt64(angle_rad * counts_per_rad_);
}

int64_t Encoder::NoisyCounts(double angle_rad) {
  if (params_.noise_std_counts <= 0.0) {
    return CountsAt(angle_rad);
  }
  // Box-Muller from the raw engine output: the engine's sequence is fixed by the standard,
  // std::normal_distribution's is not, so this is reproducible across standard libraries.
  const double u1 = (static_cast<double>(rng_() >> 11) + 1.0) * 0x1.0p-53;  // (0, 1]
  const double u2 = static_cast<double>(rng_() >> 11) * 0x1.0p-53;          // [0, 1)
  const double n = std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  const double counts =
      angle_rad * (counts_per_rev() / (2.0 * std::numbers::pi)) + n * params_.noise_std_counts;
  return FloorToInt64(counts);
}

Encoder::Reading Encoder::UpdateCountChanged(double angle_rad) {
  const int64_t previous = count_;
  count_ = noise_free_ ? CountsAt(angle_rad) : NoisyCounts(angle_rad);
  count_low_ = static_cast<double>(count_);
  Reading reading;
  reading.counts = counts();
  if (count_ == previous) {
    return reading;  // with noise, or an angle exactly on a boundary
  }
  const int64_t n = counts_per_rev();
  if (count_ < index_below_ || count_ >= index_below_ + n) {
    RecomputeIndexBelow();  // crossed a revolution boundary (or jumped): rare
  }
  // Index states are index_count + k·n. Moving up, the ones entered lie in (previous, now];
  // moving down, in [now, previous). Take the last one entered: moving up the largest state
  // ≤ now (index_below_), moving down the smallest state ≥ now.
  if (count_ > previous) {
    if (index_below_ > previous) {
      reading.index_counts = static_cast<int32_t>(static_cast<uint32_t>(index_below_));
    }
  } else {
    const int64_t last = index_below_ == count_ ? index_below_ : index_below_ + n;
    if (last < previous) {
      reading.index_counts = static_cast<int32_t>(static_cast<uint32_t>(last));
    }
  }
  return reading;
}

void Encoder::RecomputeIndexBelow() {
  const int64_t n = counts_per_rev();
  index_below_ = params_.index_count + FloorDiv(count_ - params_.index_count, n) * n;
}

void Encoder::Reset(double angle_rad) {
  count_ = CountsAt(angle_rad);
  count_low_ = static_cast<double>(count_);
  RecomputeIndexBelow();
}

}  // namespace tvs::sim
