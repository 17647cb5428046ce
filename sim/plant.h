// The simulated axis below the LM629: L298 bridge → DC motor + mirror (with friction) →
// encoder. Each LM629 sample (256 µs) the chip model calls Step() with its PWM output and
// reads back the encoder count and any index event (reference/plant.md §6.3).
#pragma once

#include <algorithm>
#include <cstdint>
#include <optional>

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
  /// the sub-steps, to round-off). Otherwise params().substeps_per_sample equal sub-steps.
  /// In each sub-step: the bridge voltage and
  /// the Karnopp friction decision are taken from the sub-step's start state and held; the
  /// motor steps exactly (ZOH) or, if stuck, only its current moves; a shaft that would
  /// reverse while slipping is stopped at ω = 0; in diode decay the current stops at 0
  /// instead of reversing; the encoder is updated.
  PlantOutput Step(double dt_s, const PwmInput& pwm);

  /// Places the shaft at `angle_rad` with `speed_rad_per_s`, zero current; the encoder
  /// follows without an index event.
  void Reset(double angle_rad, double speed_rad_per_s = 0.0);

  /// External load torque [N·m] on the shaft, positive opposes positive motion (0 by default:
  /// the mirror's windage is negligible, plant.md §5.3).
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
  /// How many Step() calls took the whole-sample fast path (for tests and profiling).
  int64_t whole_sample_steps() const { return whole_sample_steps_; }

  const PlantParams& params() const { return params_; }
  const DcMotor& motor() const { return motor_; }
  const HBridge& bridge() const { return bridge_; }
  const Friction& friction() const { return friction_; }

 private:
  bool TryWholeSample(double dt_s, const PwmInput& pwm);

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
};

}  // namespace tvs::sim
