#include "lm629/units.h"

#include <cmath>
#include <numbers>

namespace tvs::lm629 {
namespace {

constexpr double kSecondsPerMinute = 60.0;
constexpr double kRadPerRev = 2.0 * std::numbers::pi;

// Rounds a non-negative fixed-point value to the nearest word (ties away from zero) and
// range-checks it. A positive value that rounds to 0 is an error too (see units.h).
Result<uint32_t, Lm629Error> ToWord(double value, uint32_t max_word) {
  if (!std::isfinite(value) || value < 0.0)
    return Unexpected(Lm629Error::kOutOfRange);
  // Compare before rounding so huge values never reach llround (whose result would be
  // unspecified); + 0.5 keeps values that round down to max_word.
  if (value >= static_cast<double>(max_word) + 0.5)
    return Unexpected(Lm629Error::kOutOfRange);
  const long long word = std::llround(value);
  if (word == 0 && value > 0.0)
    return Unexpected(Lm629Error::kOutOfRange);
  return static_cast<uint32_t>(word);
}

Result<int32_t, Lm629Error> ToPosition(double counts) {
  if (!std::isfinite(counts))
    return Unexpected(Lm629Error::kOutOfRange);
  if (counts <= kMinPositionCounts - 0.5 || counts >= kMaxPositionCounts + 0.5) {
    return Unexpected(Lm629Error::kOutOfRange);
  }
  return static_cast<int32_t>(std::llround(counts));
}

}  // namespace

UnitConverter::UnitConverter(uint32_t clock_hz, uint32_t counts_per_rev)
    : clock_hz_(clock_hz),
      counts_per_rev_(counts_per_rev),
      sample_period_s_(static_cast<double>(kClocksPerSample) / clock_hz) {}

Result<UnitConverter, Lm629Error> UnitConverter::Create(uint32_t clock_hz,
                                                        uint32_t counts_per_rev) {
  if (clock_hz == 0 || clock_hz > kMaxClock_Hz || counts_per_rev == 0) {
    return Unexpected(Lm629Error::kInvalidArgument);
  }
  return UnitConverter(clock_hz, counts_per_rev);
}

Result<uint32_t, Lm629Error> UnitConverter::WordFromRevPerS(double rev_per_s) const {
  return ToWord(counts_per_rev_ * sample_period_s_ * rev_per_s * kFixed16_16One, kMaxVelocityWord);
}

Result<uint32_t, Lm629Error> UnitConverter::WordFromRevPerS2(double rev_per_s2) const {
  return ToWord(counts_per_rev_ * sample_period_s_ * sample_period_s_ * rev_per_s2 * kFixed16_16One,
                kMaxAccelerationWord);
}

Result<int32_t, Lm629Error> UnitConverter::PositionFromIncrements(int64_t increments) const {
  if (increments < kMinPositionCounts || increments > kMaxPositionCounts) {
    return Unexpected(Lm629Error::kOutOfRange);
  }
  return static_cast<int32_t>(increments);
}

Result<uint32_t, Lm629Error> UnitConverter::VelocityWordFromRpm(double rpm) const {
  return WordFromRevPerS(rpm / kSecondsPerMinute);
}

Result<VelocityCommand, Lm629Error> UnitConverter::VelocityCommandFromRpm(double rpm) const {
  VelocityCommand command;
  command.direction = rpm < 0.0 ? Direction::kReverse : Direction::kForward;
  GW_TRY_ASSIGN(command.word, VelocityWordFromRpm(std::fabs(rpm)));
  return command;
}

Result<uint32_t, Lm629Error> UnitConverter::AccelerationWordFromRpmPerS(double rpm_per_s) const {
  return WordFromRevPerS2(rpm_per_s / kSecondsPerMinute);
}

Result<uint16_t, Lm629Error> UnitConverter::PositionErrorThresholdFromIncrements(
    uint32_t increments) const {
  if (increments > kMaxPositionErrorThreshold)
    return Unexpected(Lm629Error::kOutOfRange);
  return static_cast<uint16_t>(increments);
}

Result<uint8_t, Lm629Error> UnitConverter::DerivativeSamplingFromUs(double interval_us) const {
  if (!std::isfinite(interval_us))
    return Unexpected(Lm629Error::kOutOfRange);
  const double samples = std::round(interval_us / sample_period_us());
  if (samples < 1.0 || samples > 256.0)
    return Unexpected(Lm629Error::kOutOfRange);
  return static_cast<uint8_t>(samples - 1.0);
}

Result<int32_t, Lm629Error> UnitConverter::PositionFromRad(double rad) const {
  return ToPosition(rad / kRadPerRev * counts_per_rev_);
}

Result<uint32_t, Lm629Error> UnitConverter::VelocityWordFromRadPerS(double rad_per_s) const {
  return WordFromRevPerS(rad_per_s / kRadPerRev);
}

Result<uint32_t, Lm629Error> UnitConverter::AccelerationWordFromRadPerS2(double rad_per_s2) const {
  return WordFromRevPerS2(rad_per_s2 / kRadPerRev);
}

double UnitConverter::RpmFromVelocityWord(int32_t word) const {
  return word / kFixed16_16One / sample_period_s_ / counts_per_rev_ * kSecondsPerMinute;
}

double UnitConverter::RpmFromRealVelocity(int16_t counts_per_sample) const {
  return counts_per_sample / sample_period_s_ / counts_per_rev_ * kSecondsPerMinute;
}

double UnitConverter::RpmPerSFromAccelerationWord(uint32_t word) const {
  return word / kFixed16_16One / (sample_period_s_ * sample_period_s_) / counts_per_rev_ *
         kSecondsPerMinute;
}

double UnitConverter::RadFromPosition(int32_t counts) const {
  return static_cast<double>(counts) / counts_per_rev_ * kRadPerRev;
}

double UnitConverter::RadPerSFromVelocityWord(int32_t word) const {
  return word / kFixed16_16One / sample_period_s_ / counts_per_rev_ * kRadPerRev;
}

double UnitConverter::RadPerSFromRealVelocity(int16_t counts_per_sample) const {
  return counts_per_sample / sample_period_s_ / counts_per_rev_ * kRadPerRev;
}

}  // namespace tvs::lm629
