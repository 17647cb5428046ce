// The LM629 PID filter as the datasheet describes it (datasheet p12
// "PID implementation"): a pure integer model, one Step() per sample period.
//
//   e      = sat16(desired − real)                         16-bit error, saturated
//   P      = kp · e
//   acc24  = sat24(acc24 + e)                              24-bit error accumulator
//   I      = clamp(ki · (acc24 >> 8), −il, +il)            top 16 of the 24 bits
//   D      = kd · (e − e_prev)   every (ds+1) samples, held in between
//   u      = sat16(P + I + D)                              16-bit output sum
//   PWM    = sign(u), min(|u| >> 8, 127)                   top 8 bits, sign/magnitude
//
// UNCERTAIN choices (docs/simulator.md, UNCERTAIN point 2, has the table):
//  * Products and the sum saturate at 16 bits instead of keeping the wrapped "bottom 16
//    bits": wrapping would reverse the drive for large errors (kp=100, e=400 -> 40000).
//  * The datasheet's "top 16 bits, shifted right eight positions, times ki" is read as one
//    shift: I = ki · (acc24 >> 8) (arithmetic shift, i.e. floor, as two's complement top
//    bits are). acc24 saturates at ±2^23; il only clamps the term (no anti-windup of acc24),
//    which is what the datasheet text says. RDSUM reads the clamped term I, matching the
//    datasheet's RDSUM range "0 to ± the integration limit".
//  * The derivative is taken at the first sample after reset or after a UDF transfer, then
//    every (ds+1) samples; e_prev is the error at the previous derivative instant (0 after
//    reset). ClearHistory() (motor off) zeroes acc24, e_prev and the held D term.
//  * The PWM magnitude is |u| >> 8 (truncation toward zero, symmetric dead zone of 256/kp
//    counts), clamped to 127, so u = −32768 gives magnitude 127.
#pragma once

#include <algorithm>
#include <cstdint>

#include "sim/lm629_io.h"

namespace tvs::sim {

class Lm629Filter {
 public:
  /// The coefficients of one filter (working registers or the LFIL input buffers).
  struct Coefficients {
    uint16_t kp = 0;
    uint16_t ki = 0;
    uint16_t kd = 0;
    uint16_t il = 0;  // integration limit: |I| <= il
    uint8_t ds = 0;   // derivative sampled every ds + 1 samples
    friend bool operator==(const Coefficients&, const Coefficients&) = default;
  };

  /// RESET: coefficients and their buffers to 0, history cleared.
  void Reset();

  // --- LFIL (input buffers) -------------------------------------------------------------
  /// Takes ds from bits 15-8 (the chip keeps no separate copy: every LFIL carries it).
  void LoadControlWord(uint16_t word);
  void LoadKp(uint16_t kp) { buffer_.kp = kp; }
  void LoadKi(uint16_t ki) { buffer_.ki = ki; }
  void LoadKd(uint16_t kd) { buffer_.kd = kd; }
  void LoadIl(uint16_t il) { buffer_.il = il; }

  /// UDF: the buffers become the working filter at the start of the next sample
  /// (synchronised with the filter computation, datasheet p18).
  void Update() { update_pending_ = true; }
  /// Signals bit 13: UDF issued, working filter not yet updated.
  bool update_pending() const { return update_pending_; }

  /// One sample: returns the 16-bit output sum u. Allocation-free. Inline: it runs once per
  /// chip sample, and the call was a third of the chip's per-sample instructions.
  int16_t Step(int32_t desired_position, int32_t real_position) {
    if (update_pending_) {
      working_ = buffer_;
      update_pending_ = false;
      countdown_ = 0;
    }
    const int32_t e = Saturate16(int64_t{desired_position} - real_position);
    error_ = static_cast<int16_t>(e);

    const int64_t p = int64_t{working_.kp} * e;

    accumulator_ = std::clamp(accumulator_ + e, kMin24, kMax24);
    const int64_t il = working_.il;
    const int64_t i = std::clamp(int64_t{working_.ki} * (accumulator_ >> 8), -il, il);
    integral_term_ = Saturate16(i);

    if (countdown_ == 0) {
      derivative_term_ = int64_t{working_.kd} * (e - previous_error_);
      previous_error_ = e;
      countdown_ = working_.ds;
    } else {
      --countdown_;
    }

    output_ = Saturate16(p + integral_term_ + derivative_term_);
    return output_;
  }

  /// Motor off: integral accumulator, derivative history and held D term to 0.
  void ClearHistory();

  /// RDSUM: the (il-limited) integral term of the last sample.
  int16_t integration_term() const { return integral_term_; }
  /// The saturated position error of the last sample.
  int16_t position_error() const { return error_; }
  /// The 24-bit accumulator (sign-extended), for tests and diagnostics.
  int32_t accumulator() const { return accumulator_; }
  int16_t output() const { return output_; }
  const Coefficients& working() const { return working_; }
  const Coefficients& buffered() const { return buffer_; }

 private:
  static constexpr int64_t kMax16 = 0x7FFF;
  static constexpr int64_t kMin16 = -0x8000;
  static constexpr int32_t kMax24 = 0x7FFFFF;  // 24-bit accumulator (datasheet p12)
  static constexpr int32_t kMin24 = -0x800000;
  static int16_t Saturate16(int64_t v) {
    return static_cast<int16_t>(std::clamp(v, kMin16, kMax16));
  }

  Coefficients buffer_;
  Coefficients working_;
  bool update_pending_ = false;
  int32_t accumulator_ = 0;     // 24-bit signed
  int32_t previous_error_ = 0;  // error at the previous derivative instant
  int64_t derivative_term_ = 0;
  int countdown_ = 0;  // samples until the next derivative instant
  int16_t error_ = 0;
  int16_t integral_term_ = 0;
  int16_t output_ = 0;
};

/// The LM629's PWM outputs for a filter output sum u (see the header comment): the sign of
/// u and min(|u| >> 8, 127). Never motor_off (the chip decides that).
constexpr Lm629MotorOutput PwmFromFilterOutput(int16_t u) {
  const int magnitude = (u < 0 ? -int{u} : int{u}) >> 8;
  return Lm629MotorOutput{
      false,
      u < 0,
      static_cast<uint8_t>(magnitude < kPwmMaxMagnitude ? magnitude : kPwmMaxMagnitude)};
}

}  // namespace tvs::sim
