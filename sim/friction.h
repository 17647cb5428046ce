// Coulomb + Stribeck friction with true stiction for a fixed step: the Karnopp stick/slip
// model (docs/simulator.md "Modelling choices and why"). The viscous term b·ω is part of
// the motor's linear model (DcMotor::Params::viscous_Nm_s_per_rad), where the ZOH is exact.
//
// Why Karnopp: the plain map sgn(ω)·T(ω) chatters around ω = 0 at a fixed step and cannot hold
// a standstill, and standstill is where the LM629 loop's final error is decided. LuGre needs
// bristle parameters nobody has measured for this motor and sub-steps ≤ 50 µs; tanh smoothing
// lets the shaft creep under any torque. Karnopp holds the shaft exactly and costs one compare.
#pragma once

#include <cmath>

namespace tvs::sim {

class Friction {
 public:
  struct Params {
    // Coulomb (kinetic) torque T_C [derived: intercept of kt·I0 against ω,
    // 0.19 mNm; maxon's M_VA 0.25 mNm ± 33 %]. 0.2 mNm chosen.
    double coulomb_Nm = 2.0e-4;
    // Static (breakaway) torque T_S. [assumed] 1.5 × T_C (brush motors show 1.2-2 ×).
    double static_Nm = 3.0e-4;
    // Stribeck velocity ω_s. [assumed] in the 0.05-1 rad/s range usual for brush friction.
    double stribeck_speed_rad_per_s = 0.2;
    // Stribeck shape exponent δ: 2 = Gaussian, 1 = Tustin (Virgala 2013).
    double stribeck_exponent = 2.0;
    // Karnopp stick band ±Δω. It must exceed the speed one sub-step of static torque can
    // change, T_S·h/J = 3e-4 · 32e-6 / 1.085e-6 ≈ 0.009 rad/s (for h = 32 µs), or a stopping
    // shaft can jump over the band. 0.02 rad/s ≈ 2.2 × that; it is 0.003 rev/s, far below
    // any speed the LM629 commands (1 count/sample = 0.95 rev/s).
    double stick_band_rad_per_s = 0.02;

    friend bool operator==(const Params&, const Params&) = default;
  };

  /// The friction decision for one sub-step.
  struct Decision {
    bool stuck = false;
    // Friction torque [N·m], positive opposes positive motion (it enters DcMotor::Step as
    // load). When stuck it equals the driving torque (the shaft is held exactly).
    double torque_Nm = 0.0;
  };

  Friction();
  explicit Friction(const Params& params);

  /// Static Stribeck map [T_C + (T_S − T_C)·exp(−(|ω|/ω_s)^δ)]·sgn(ω); 0 at ω = 0.
  double SlipTorque(double speed_rad_per_s) const {
    if (speed_rad_per_s == 0.0) {
      return 0.0;
    }
    const Params& p = params_;
    const double x = std::abs(speed_rad_per_s) / p.stribeck_speed_rad_per_s;
    const double shape = p.stribeck_exponent == 2.0 ? x * x : std::pow(x, p.stribeck_exponent);
    // Past shape 36 the Stribeck excess is below 2e−16 of itself: skip the exp (hot path).
    const double magnitude = shape > 36.0
                                 ? p.coulomb_Nm
                                 : p.coulomb_Nm + (p.static_Nm - p.coulomb_Nm) * std::exp(-shape);
    return speed_rad_per_s > 0.0 ? magnitude : -magnitude;
  }

  /// Karnopp decision for a sub-step that starts at `speed_rad_per_s` with `drive_Nm`
  /// (motor torque minus external load) acting on the shaft:
  /// - |ω| < band and |drive| ≤ T_S: stuck, torque = drive (the caller holds ω = 0).
  /// - |ω| < band and |drive| > T_S: breakaway, torque = T_S·sgn(drive).
  /// - otherwise slip: torque = SlipTorque(ω).
  /// The caller must also stop the shaft at ω = 0 if ω changes sign within a slipping
  /// sub-step: friction alone never reverses the motion.
  /// Inline: it runs once per plant sub-step.
  Decision Evaluate(double speed_rad_per_s, double drive_Nm) const {
    const Params& p = params_;
    if (std::abs(speed_rad_per_s) < p.stick_band_rad_per_s) {
      if (std::abs(drive_Nm) <= p.static_Nm) {
        return {true, drive_Nm};
      }
      return {false, drive_Nm > 0.0 ? p.static_Nm : -p.static_Nm};
    }
    return {false, SlipTorque(speed_rad_per_s)};
  }

  const Params& params() const { return params_; }

 private:
  Params params_;
};

}  // namespace tvs::sim
