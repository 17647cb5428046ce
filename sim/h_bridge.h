// ST L298(N) full bridge driven by the LM629's sign/magnitude PWM, as an averaged model:
// the terminal voltage averaged over one PWM period (ST L298 datasheet).
//
// Modelling choice (docs/simulator.md "Modelling choices and why"): the plant's sub-step is one PWM
// period (32 µs at the assumed 31.25 kHz, 8 per 256 µs sample), and each sub-step gets the
// period-average voltage D·v_on + (1 − D)·v_off. Why averaged and not switch-level: for the
// DCX 22 L Set A winding (L = 0.746 mH) the current ripple at 31 kHz is about 0.13 A
// peak-to-peak and it averages out in the torque; position work needs the mean.
// A switch-level model is needed only for low-inductance windings or fast-decay discontinuous
// conduction, neither of which this model claims to cover.
//
// UNCERTAIN (no TVS schematic was found): how the TVS wires the L298. Chosen here: PWM on the IN
// pins with EN high ("slow decay"): in the off-time both sink transistors conduct and short the
// motor through about drop_slope_Ohm. The EN-chopping wiring (fast decay through the
// freewheel diodes, discontinuous conduction) is NOT modelled for PWM.
#pragma once

#include <array>
#include <cstdint>

namespace tvs::sim {

/// The LM629's motor outputs for one sample: sign pin, magnitude (duty) pin, or motor off.
struct PwmInput {
  bool motor_off = true;  // outputs disabled (LM629 reset / "motor off" / bridge EN low)
  bool negative = false;  // sign pin: true drives negative torque
  uint8_t magnitude = 0;  // duty = min(magnitude, pwm_levels) / pwm_levels
};

class HBridge {
 public:
  struct Params {
    double supply_V = 12.0;  // Vs. UNCERTAIN: the brief's 12 V, not confirmed by the TVS paper
    // Source + sink saturation as one piecewise-linear drop V0 + Rb·|i|, fitted through the
    // datasheet's typical totals 2.55 V at 1 A and 3.7 V at 2 A (ST L298 datasheet; fit derived).
    double drop_offset_V = 1.4;
    double drop_slope_Ohm = 1.15;
    // Forward voltage of each external freewheel diode (the L298 has none inside, ST
    // L298 datasheet). [assumed] 1.0 V for a fast-recovery silicon diode at about 1 A.
    double diode_forward_V = 1.0;
    // Magnitude that means 100 % duty. The LM629 outputs sign + 7-bit magnitude, 1 level =
    // 1/128 of full duty (LM629 sign + 7-bit magnitude), so 127 gives 127/128; larger values clamp
    // to 100 %.
    int pwm_levels = 128;

    friend bool operator==(const Params&, const Params&) = default;
  };

  /// How the bridge connects the motor during this sub-step.
  enum class Conduction : uint8_t {
    kDriven,      // PWM active: averaged on/off voltage
    kDiodeDecay,  // motor off with current flowing: current returns to Vs through the diodes
    kOpen,        // motor off with no current: terminals float, the motor coasts
  };

  /// The sub-step's terminal voltage as a source behind a series resistance:
  /// v = source_V − series_Ohm·i. The series part is exact in DcMotor's ZOH; the source is held.
  struct Output {
    double source_V = 0.0;
    double series_Ohm = 0.0;
    Conduction conduction = Conduction::kOpen;
    double TerminalVoltage(double current_A) const { return source_V - series_Ohm * current_A; }
  };

  HBridge();
  explicit HBridge(const Params& params);

  /// Terminal voltage for one sub-step, given the current and back-EMF at its start.
  /// Driven, current along the drive sign s (or zero): on-time s·(Vs − V0) − Rb·i, off-time
  /// (slow decay, motor shorted by the sink pair) −Rb·i, so the average is
  /// source = D·s·(Vs − V0) behind series = Rb, linear in i. (The off-time offset is
  /// neglected so the current can cross zero smoothly, [assumed].)
  /// Driven, current against s: in the on-time it flows back to Vs through the diodes,
  /// s·(Vs + 2·VF); the average D·s·(Vs + 2·VF) − (1 − D)·Rb·i is returned as a held
  /// source with series 0 (this lasts a sub-step or two at a reversal).
  /// Driven with duty 0 (magnitude 0, motor on): source 0 behind series Rb for either current
  /// sign (the sink pair shorts the motor for the whole period).
  /// Motor off: i ≠ 0 → −sgn(i)·(Vs + 2·VF), kDiodeDecay (the caller stops i at zero);
  /// i = 0 → the back-EMF itself (no current flows), kOpen.
  /// Inline: it runs once per plant sub-step.
  Output Drive(const PwmInput& pwm, double current_A, double back_emf_V) const {
    const Params& p = params_;
    const double diode_V = p.supply_V + 2.0 * p.diode_forward_V;
    if (pwm.motor_off) {
      if (current_A > 0.0) {
        return {-diode_V, 0.0, Conduction::kDiodeDecay};
      }
      if (current_A < 0.0) {
        return {diode_V, 0.0, Conduction::kDiodeDecay};
      }
      return {back_emf_V, 0.0, Conduction::kOpen};
    }
    const double s = pwm.negative ? -1.0 : 1.0;
    const double duty = Duty(pwm);
    if (duty == 0.0) {
      // No on-time: the sink pair shorts the motor for the whole period, whatever the sign pin
      // and the current's direction, so −Rb·i is exact (no held source).
      return {0.0, p.drop_slope_Ohm, Conduction::kDriven};
    }
    if (s * current_A >= 0.0) {
      return {duty * s * (p.supply_V - p.drop_offset_V), p.drop_slope_Ohm, Conduction::kDriven};
    }
    return {
        duty * s * diode_V - (1.0 - duty) * p.drop_slope_Ohm * current_A, 0.0, Conduction::kDriven};
  }

  /// Duty cycle 0..1 that `pwm` commands (0 when the motor is off).
  double Duty(const PwmInput& pwm) const { return pwm.motor_off ? 0.0 : duty_[pwm.magnitude]; }

  const Params& params() const { return params_; }

 private:
  Params params_;
  // Duty per magnitude, min(magnitude, pwm_levels) / pwm_levels, computed once (the division
  // was on the plant's per-sub-step path).
  std::array<double, 256> duty_{};
};

}  // namespace tvs::sim
