// The plant as it was before the sub-step path was optimised (verbatim copy of sim/plant.cpp at
// 31c8353), kept as a test-only reference: Plant.* tests replay the same PWM into both and
// check the optimised path against it within a stated tolerance (docs/simulator.md).
#include "sim/plant_reference.h"

#include <cmath>

namespace tvs::sim {

ReferencePlant::ReferencePlant(const PlantParams& params)
    : params_(ApplyFrictionSpread(params)),
      motor_(params_.motor),
      bridge_(params_.bridge),
      friction_(params_.friction),
      encoder_(params_.encoder) {
  GW_CHECK(ValidatePlantParams(params_).has_value());
  // Above this speed the Stribeck excess is below e^−36 ≈ 2e−16 of itself: friction is
  // exactly Coulomb in double precision, so a whole sample is one linear ZOH step.
  const Friction::Params& f = params_.friction;
  fast_min_speed_rad_per_s_ =
      std::max(f.stribeck_speed_rad_per_s * std::pow(36.0, 1.0 / f.stribeck_exponent),
               f.stick_band_rad_per_s);
}

bool ReferencePlant::TryWholeSample(double dt_s, const PwmInput& pwm) {
  if (!params_.whole_sample_fast_path || pwm.motor_off) {
    return false;
  }
  Eigen::Vector3d& x = motor_.mutable_state().x;
  const double s = pwm.negative ? -1.0 : 1.0;
  const double i0 = x(0);
  const double w0 = x(1);
  // With duty 0 the bridge is a plain short (−Rb·i) for either current sign, so the model is
  // linear whatever the current does; otherwise a current against the drive means diode
  // conduction in the on-time, which is sub-stepped.
  const bool zero_duty = bridge_.Duty(pwm) == 0.0;
  if (!zero_duty && s * i0 < 0.0) {
    return false;
  }
  const double kt = params_.motor.torque_constant_Nm_per_A;
  const HBridge::Output bridge = bridge_.Drive(pwm, i0, 0.0);
  const Eigen::Vector3d before = x;
  if (w0 == 0.0) {
    // Held by stiction: the current moves monotonically (one exponential) from i0 towards
    // source/(R + Rb), so the sub-stepped model sticks in every sub-step exactly when both end
    // points are within static friction. The result is then identical to it.
    const Friction::Decision start = friction_.Evaluate(0.0, kt * i0 - load_Nm_);
    if (!start.stuck) {
      return false;
    }
    motor_.StepLocked(dt_s, bridge.source_V, bridge.series_Ohm);
    if (!friction_.Evaluate(0.0, kt * x(0) - load_Nm_).stuck || (!zero_duty && s * x(0) < 0.0)) {
      x = before;
      return false;
    }
    stuck_ = true;
  } else {
    if (std::abs(w0) < fast_min_speed_rad_per_s_) {
      return false;
    }
    const double coulomb_Nm = w0 > 0.0 ? params_.friction.coulomb_Nm : -params_.friction.coulomb_Nm;
    motor_.Step(dt_s, bridge.source_V, coulomb_Nm + load_Nm_, bridge.series_Ohm);
    // The linear step is valid if current and speed kept their signs and the speed stayed
    // clear of the Stribeck region; checked at the end point, otherwise redo sub-stepped.
    if ((!zero_duty && s * x(0) < 0.0) || x(1) * w0 <= 0.0 ||
        std::abs(x(1)) < fast_min_speed_rad_per_s_) {
      x = before;
      return false;
    }
    stuck_ = false;
  }
  voltage_V_ = bridge.TerminalVoltage(x(0));
  ++whole_sample_steps_;
  return true;
}

PlantOutput ReferencePlant::Step(double dt_s, const PwmInput& pwm) {
  GW_CHECK(dt_s > 0.0);
  PlantOutput out;
  if (TryWholeSample(dt_s, pwm)) {
    const Encoder::Reading reading = encoder_.Update(angle_rad());
    out.encoder_counts = reading.counts;
    out.index_counts = reading.index_counts;
    return out;
  }
  const int n = params_.substeps_per_sample;
  const double h = dt_s / n;
  const double kt = params_.motor.torque_constant_Nm_per_A;
  const double ke = params_.motor.back_emf_constant_V_s_per_rad;
  Eigen::Vector3d& x = motor_.mutable_state().x;
  for (int k = 0; k < n; ++k) {
    const double i0 = x(0);
    const double w0 = x(1);
    const HBridge::Output bridge = bridge_.Drive(pwm, i0, ke * w0);
    const Friction::Decision friction = friction_.Evaluate(w0, kt * i0 - load_Nm_);
    const double load_Nm = friction.torque_Nm + load_Nm_;
    double source_V = bridge.source_V;
    // Whether the current ends the sub-step at exactly zero (terminals floating).
    bool zero_current = bridge.conduction == HBridge::Conduction::kOpen;
    if (zero_current && !friction.stuck) {
      // Floating terminals: no current flows, whatever the back-EMF does in the sub-step.
      source_V = motor_.VoltageToReachCurrent(h, 0.0, load_Nm);
    }
    if (friction.stuck) {
      motor_.StepLocked(h, source_V, bridge.series_Ohm);
      // Locked, the decay is a plain exponential towards −(Vs + 2·VF)/R; it stops at zero.
      zero_current = zero_current ||
                     (bridge.conduction == HBridge::Conduction::kDiodeDecay && i0 * x(0) <= 0.0);
    } else {
      const Eigen::Vector3d before = x;
      motor_.Step(h, source_V, load_Nm, bridge.series_Ohm);
      if (bridge.conduction == HBridge::Conduction::kDiodeDecay && i0 * x(0) <= 0.0) {
        // The diodes block a reversed current: the decay ended inside this sub-step. Redo it
        // with the voltage that ends it at i = 0; holding the full −(Vs + 2·VF) to the end
        // would drive a reversed current pulse (up to ~1 A at speed) and brake the shaft.
        x = before;
        source_V = motor_.VoltageToReachCurrent(h, 0.0, load_Nm);
        motor_.Step(h, source_V, load_Nm);
        zero_current = true;
      }
      // Friction stops a shaft, it never turns it round (Karnopp). A real
      // reversal by drive torque resumes from ω = 0 in the next sub-step (32 µs later).
      if ((w0 > 0.0 && x(1) < 0.0) || (w0 < 0.0 && x(1) > 0.0)) {
        x(1) = 0.0;
      }
    }
    if (zero_current) {
      x(0) = 0.0;  // exact up to round-off already; make it exactly zero
    }
    const Encoder::Reading reading = encoder_.Update(x(2));
    if (reading.index_counts.has_value()) {
      out.index_counts = reading.index_counts;
    }
    voltage_V_ = zero_current ? source_V : bridge.TerminalVoltage(x(0));
    stuck_ = friction.stuck;
  }
  out.encoder_counts = encoder_.counts();
  return out;
}

void ReferencePlant::Reset(double angle_rad, double speed_rad_per_s) {
  motor_.mutable_state().x = Eigen::Vector3d(0.0, speed_rad_per_s, angle_rad);
  encoder_.Reset(angle_rad);
  stuck_ = false;
}

}  // namespace tvs::sim
