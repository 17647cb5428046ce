// The LM629 chip model's interface to the motor plant (sim/plant*): plain structs, so the
// plant and the chip meet without depending on each other. Once per sample period the chip
// reads an Lm629EncoderInput and then drives an Lm629MotorOutput.
#pragma once

#include <cstdint>

namespace tvs::sim {

/// What the encoder hands the chip at a sample instant.
struct Lm629EncoderInput {
  /// Quadrature count (4 per encoder line) since power-up; wraps like a 32-bit register.
  /// The chip subtracts its home offset (RESET, DFH) to get the real position.
  int32_t counts = 0;
  /// True when an index pulse (IN, A and B all low) occurred since the previous sample;
  /// `index_counts` is the quadrature count at that instant.
  bool index_pulse = false;
  int32_t index_counts = 0;
  friend bool operator==(const Lm629EncoderInput&, const Lm629EncoderInput&) = default;
};

/// The LM629's sign/magnitude PWM outputs (datasheet "8-bit sign-magnitude PWM";
/// TI E2E answers: sign plus 7-bit magnitude).
///
/// UNCERTAIN (docs/simulator.md, UNCERTAIN point 1), chosen here and in docs/simulator.md:
///  * magnitude is 0..127 and the duty cycle is magnitude / 128 (kPwmFullScale), one PWM
///    period is kPwmPeriodClocks = 256 clocks (31.25 kHz at 8 MHz), one step = 2 clocks;
///  * `negative` is the sign pin (true = reverse drive); the H-bridge model decides which
///    pin level that is;
///  * motor off (reset, LPES trip, LTRJ bit 8) outputs magnitude 0 (no pulses) and
///    `motor_off` = true so the plant can tell "coasting because off" from "zero command".
struct Lm629MotorOutput {
  bool motor_off = true;
  bool negative = false;
  uint8_t magnitude = 0;  // 0..127

  /// Signed duty in [-127, 127] / 128.
  constexpr int SignedMagnitude() const { return negative ? -magnitude : magnitude; }
  /// Signed duty cycle in [-127/128, 127/128].
  constexpr double Duty() const { return SignedMagnitude() / 128.0; }
  friend bool operator==(const Lm629MotorOutput&, const Lm629MotorOutput&) = default;
};

inline constexpr int kPwmFullScale = 128;     // duty = magnitude / 128
inline constexpr int kPwmMaxMagnitude = 127;  // 7-bit magnitude
inline constexpr int kPwmPeriodClocks = 256;  // UNCERTAIN: not in the datasheet text read

}  // namespace tvs::sim
