// Unit conversions between EPOS-style units (docs/architecture.md "Units and identity": position in
// increments = quadrature counts, velocity in rpm, acceleration in rpm/s), SI units (rad,
// rad/s, rad/s^2) and the LM629's own units (LM629 datasheet user units; docs/lm629.md):
//   position      counts (4 per encoder line), signed, -2^30 .. 2^30-1
//   velocity      counts/sample   x 65536 (16.16 fixed point), positive, <= 3FFFFFFFh
//   acceleration  counts/sample^2 x 65536 (16.16 fixed point), positive, <= 3FFFFFFFh
//   sample period T = 2048 / fclk (256 us at 8 MHz, 341.33 us at 6 MHz; datasheet Table 1)
// Formulas as in eftl93, krobot and Pardini (R = counts per revolution):
//   V = round(R * T * rev/s * 65536),  A = round(R * T^2 * rev/s^2 * 65536).
//
// Rounding: to nearest, ties away from zero (std::llround), applied once, at the end.
// Range: a value the chip cannot represent is kOutOfRange, never wrapped or clamped. That
// includes a non-zero velocity or acceleration that rounds to 0 (the chip would then never
// move: a silent stall), and any negative velocity/acceleration magnitude. This is a
// project choice (the datasheet says nothing about host-side rounding): see docs/lm629.md.
#pragma once

#include <cstdint>

#include "lm629/commands.h"
#include "lm629/error.h"
#include "protocol/result.h"

namespace tvs::lm629 {

inline constexpr uint32_t kClocksPerSample = 2048;  // datasheet Table 1, note 8
inline constexpr uint32_t kClock8MHz_Hz = 8'000'000;
inline constexpr uint32_t kClock6MHz_Hz = 6'000'000;
inline constexpr uint32_t kMaxClock_Hz = 8'000'000;  // -8 parts: 125 ns min clock period
/// This project's encoder: 1024 lines x 4 (quadrature) = 4096 counts per revolution.
inline constexpr uint32_t kTvsCountsPerRev = 4096;
/// 1.0 in 16.16 fixed point.
inline constexpr double kFixed16_16One = 65536.0;

/// A signed velocity split the way LTRJ needs it: magnitude word + direction bit 12.
struct VelocityCommand {
  Direction direction = Direction::kForward;
  uint32_t word = 0;  // 16.16 counts/sample, 0 .. kMaxVelocityWord
  friend bool operator==(const VelocityCommand&, const VelocityCommand&) = default;
};

/// Converts between user units and chip units for one chip clock and encoder resolution.
/// Immutable value type; create with Create().
class UnitConverter {
 public:
  /// @returns kInvalidArgument if clock_hz is 0 or above 8 MHz, or counts_per_rev is 0.
  static Result<UnitConverter, Lm629Error> Create(uint32_t clock_hz, uint32_t counts_per_rev);

  uint32_t clock_hz() const { return clock_hz_; }
  uint32_t counts_per_rev() const { return counts_per_rev_; }
  /// T = 2048 / fclk, in seconds / microseconds.
  double sample_period_s() const { return sample_period_s_; }
  double sample_period_us() const { return sample_period_s_ * 1e6; }

  // ---- EPOS units -> chip. Each returns kOutOfRange as described in the file comment.

  /// Increments are quadrature counts, so this is the identity plus the ±2^30 range check.
  Result<int32_t, Lm629Error> PositionFromIncrements(int64_t increments) const;
  /// Velocity magnitude in rpm (>= 0) -> 16.16 counts/sample word.
  Result<uint32_t, Lm629Error> VelocityWordFromRpm(double rpm) const;
  /// Signed velocity in rpm (CiA 402 target velocity) -> direction + magnitude word.
  Result<VelocityCommand, Lm629Error> VelocityCommandFromRpm(double rpm) const;
  /// Acceleration in rpm/s (>= 0) -> 16.16 counts/sample^2 word.
  Result<uint32_t, Lm629Error> AccelerationWordFromRpmPerS(double rpm_per_s) const;
  /// Following-error window in increments -> LPEI/LPES threshold (0 .. 7FFFh).
  Result<uint16_t, Lm629Error> PositionErrorThresholdFromIncrements(uint32_t increments) const;
  /// Derivative sampling interval in us -> LFIL ds code (interval = (ds + 1) * T, ds
  /// 0-255). Rounds to the nearest whole number of samples.
  Result<uint8_t, Lm629Error> DerivativeSamplingFromUs(double interval_us) const;

  // ---- SI -> chip.

  Result<int32_t, Lm629Error> PositionFromRad(double rad) const;
  Result<uint32_t, Lm629Error> VelocityWordFromRadPerS(double rad_per_s) const;
  Result<uint32_t, Lm629Error> AccelerationWordFromRadPerS2(double rad_per_s2) const;

  // ---- chip -> EPOS / SI. Exact (no rounding here: the caller rounds to its own type).

  int64_t IncrementsFromPosition(int32_t counts) const { return counts; }
  /// `word` is signed 16.16 counts/sample, as RDDV returns it.
  double RpmFromVelocityWord(int32_t word) const;
  /// `counts_per_sample` is RDRV's signed integer counts/sample.
  double RpmFromRealVelocity(int16_t counts_per_sample) const;
  double RpmPerSFromAccelerationWord(uint32_t word) const;
  double RadFromPosition(int32_t counts) const;
  double RadPerSFromVelocityWord(int32_t word) const;
  double RadPerSFromRealVelocity(int16_t counts_per_sample) const;
  /// Derivative sampling interval of LFIL code `ds`, in us.
  double DerivativeIntervalUs(uint8_t ds) const { return (ds + 1.0) * sample_period_us(); }

 private:
  UnitConverter(uint32_t clock_hz, uint32_t counts_per_rev);
  Result<uint32_t, Lm629Error> WordFromRevPerS(double rev_per_s) const;
  Result<uint32_t, Lm629Error> WordFromRevPerS2(double rev_per_s2) const;

  uint32_t clock_hz_;
  uint32_t counts_per_rev_;
  double sample_period_s_;
};

}  // namespace tvs::lm629
