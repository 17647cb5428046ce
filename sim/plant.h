// The simulated axis below the LM629: L298 bridge → DC motor + mirror (with friction) →
// encoder. Each LM629 sample (256 µs) the chip model calls Step() with its PWM output and
// reads back the encoder count and any index event (docs/simulator.md "The plant model").
#pragma once

#include <algorithm>
#include <cstdint>
#include <optional>
#include <vector>

#include "sim/dc_motor.h"
#include "sim/encoder.h"
#include "sim/friction.h"
#include "sim/h_bridge.h"
#include "sim/plant_params.h"

namespace tvs::sim {

/// What the chip reads from the plant at the end of a sample.
struct PlantOutput {
  int32_t encoder_counts = 0;  // quadrature count (4096/rev by default), wraps modulo 2^32
  // The count of the index state if the shaft entered it during the step (the last one if
  // several); the LM629 latches its index position from this.
  std::optional<int32_t> index_counts;
};

class Plant {
 public:
  /// `params` must satisfy ValidatePlantParams (components GW_CHECK it). The friction
  /// spread, if any, is applied here (ApplyFrictionSpread), so params() shows the values used.
  explicit Plant(const PlantParams& params = PlantParams{});

  /// Advances dt_s with `pwm` held (the LM629 output is a zero-order hold).
  /// Fast path (params().whole_sample_fast_path): when the shaft is held by stiction for the
  /// whole sample, or is driven with the current along the drive and the speed well clear of
  /// zero and of the Stribeck region, the sample is one exact linear ZOH step (same result as
  /// the sub-steps, to round-off). Otherwise params().substeps_per_sample equal sub-steps,
  /// runs of which the slip path (set_slip_path) may replace by one segment.
  /// In each sub-step: the bridge voltage and
  /// the Karnopp friction decision are taken from the sub-step's start state and held; the
  /// motor steps exactly (ZOH) or, if stuck, only its current moves; a shaft that would
  /// reverse while slipping is stopped at ω = 0; in diode decay the current stops at 0
  /// instead of reversing; the encoder is updated.
  PlantOutput Step(double dt_s, const PwmInput& pwm);

  /// Places the shaft at `angle_rad` with `speed_rad_per_s`, zero current; the encoder
  /// follows without an index event.
  void Reset(double angle_rad, double speed_rad_per_s = 0.0);
  /// As Reset() with the current too (a full state, e.g. to compare one step of two models).
  void SetState(double current_A, double speed_rad_per_s, double angle_rad) {
    Reset(angle_rad, speed_rad_per_s);
    motor_.mutable_state().x(0) = current_A;
  }

  /// External load torque [N·m] on the shaft, positive opposes positive motion (0 by default:
  /// the mirror's windage is negligible).
  void set_load_Nm(double load_Nm) { load_Nm_ = load_Nm; }

  // True state, for plots and checks.
  double angle_rad() const { return motor_.state().angle_rad(); }
  double speed_rad_per_s() const { return motor_.state().speed_rad_per_s(); }
  double current_A() const { return motor_.state().current_A(); }
  /// Terminal voltage of the last sub-step (PWM-period average).
  double voltage_V() const { return voltage_V_; }
  /// Whether stiction held the shaft in the last sub-step.
  bool stuck() const { return stuck_; }
  int32_t encoder_counts() const { return encoder_.counts(); }
  /// How many Step() calls took the exact whole-sample fast path (for tests and profiling).
  int64_t whole_sample_steps() const { return whole_sample_steps_; }
  /// How many Step() calls advanced at least one slip segment (set_slip_path).
  int64_t slip_sample_steps() const { return slip_sample_steps_; }

  /// The slip path (on by default; only with params().whole_sample_fast_path and the motor
  /// on): where the shaft slips in the Stribeck region (Δω ≤ |ω| < 6·ω_s) with the bridge
  /// linear (s·i ≥ 0 or duty 0), the rest of the sample is one ZOH segment with the friction
  /// torque ramped linearly (first-order hold) from T(ω0) to T(ω1), ω1 predicted by a ZOH
  /// step with T(ω0) (Heun). ω is checked at every sub-step instant: if it would leave its sign
  /// or enter the stick band at instant j, the segment ends at j − 1 and the sub-step that
  /// stops or sticks the shaft is taken as in the sub-stepped model; a sub-step is also taken
  /// where no segment applies (current against the drive, stick band), and the rest is tried
  /// again as a segment after it. Not exact: 8 sub-steps that each freeze T at their start
  /// become one second-order step. Tolerance against the sub-stepped model and a 256-sub-step
  /// reference: Plant.SlipPath_* tests, docs/simulator.md "Cost".
  void set_slip_path(bool on) { slip_path_ = on; }

  const PlantParams& params() const { return params_; }
  const DcMotor& motor() const { return motor_; }
  const HBridge& bridge() const { return bridge_; }
  const Friction& friction() const { return friction_; }

 private:
  bool TryWholeSample(double dt_s, const PwmInput& pwm);
  // The rest of Step() when the whole-sample fast path does not apply.
  PlantOutput StepSubstepped(const PwmInput& pwm);
  // A slip segment of m sub-steps (series Rb): its ZOH, the load column of its ramp matrix
  // R(m·h), and per inner sub-step instant t_j = j·h (j = 1..m−1) the ω row, one vector per
  // column: ω(t_j) = phi_i·i0 + phi_w·ω0 + gamma_v·v + gamma_t·T0 + ramp_t·(T1 − T0)
  // (Φ's θ column is 0 in the ω row: speed does not depend on angle).
  struct SlipSegment {
    DcMotor::Zoh zoh;
    Eigen::Vector3d ramp_load = Eigen::Vector3d::Zero();
    std::vector<double> phi_i, phi_w, gamma_v, gamma_t, ramp_t;
  };
  // Samples with at most this many sub-steps can be split into segments (the tables grow as
  // n²/2 rows); more sub-steps take the slip path only for the whole sample.
  static constexpr int kMaxSplitSubsteps = 16;
  /// 0: done (state advanced by the segment); −1: the segment does not apply here (stick band,
  /// bridge not linear, |ω| on the exact fast path's side); j ≥ 1: ω would leave its sign or
  /// enter the stick band at the segment's sub-step instant j (state unchanged).
  int TrySlipSegment(const SlipSegment& seg, const PwmInput& pwm);
  // One sub-step of the sub-stepped model (see Step()).
  void SubStep(const PwmInput& pwm, PlantOutput& out);
  static void AddIndex(const Encoder::Reading& reading, PlantOutput& out) {
    if (reading.index_counts.has_value()) {
      out.index_counts = reading.index_counts;
    }
  }
  // Fetches the discretisations a sample of dt_s needs (sub-step with series Rb and 0, whole
  // sample with Rb) once, so the sub-step loop looks nothing up.
  // Served from a per-thread cache of recent parameter sets, else ComputeDiscretisation().
  void Discretise(double dt_s);
  void ComputeDiscretisation(double dt_s);
  const DcMotor::Zoh& WholeZoh(double dt_s, double series_Ohm) {
    // The whole-sample path always has the bridge's Rb in series; anything else (a zero
    // drop_slope_Ohm is the only way) goes through the motor's cache.
    return series_Ohm == whole_rb_.series_Ohm ? whole_rb_ : motor_.Discretised(dt_s, series_Ohm);
  }

  PlantParams params_;
  DcMotor motor_;
  HBridge bridge_;
  Friction friction_;
  Encoder encoder_;
  double load_Nm_ = 0.0;
  double voltage_V_ = 0.0;
  bool stuck_ = false;
  double fast_min_speed_rad_per_s_ = 0.0;
  int64_t whole_sample_steps_ = 0;
  double zoh_dt_s_ = 0.0;  // the dt_s the three below belong to (0 = none yet)
  DcMotor::Zoh sub_0_;
  DcMotor::Zoh sub_rb_;
  DcMotor::Zoh whole_rb_;
  std::vector<SlipSegment> slip_segments_;  // index m − 1 (or only m = n, index 0)
  bool slip_path_ = true;
  int64_t slip_sample_steps_ = 0;
};

}  // namespace tvs::sim
