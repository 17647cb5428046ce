// Test-only: the sim::Plant implementation before the sub-step path was optimised, kept
// verbatim (sim/plant_reference.cpp) so tests can compare the optimised path against it.
// Not part of gw_sim_plant; only sim_plant_test compiles it.
#pragma once

#include <cstdint>

#include "sim/dc_motor.h"
#include "sim/encoder.h"
#include "sim/friction.h"
#include "sim/h_bridge.h"
#include "sim/plant.h"
#include "sim/plant_params.h"

namespace tvs::sim {

class ReferencePlant {
 public:
  explicit ReferencePlant(const PlantParams& params = PlantParams{});

  /// As Plant::Step before the optimisation (31c8353).
  PlantOutput Step(double dt_s, const PwmInput& pwm);
  void Reset(double angle_rad, double speed_rad_per_s = 0.0);
  /// As Reset() with the current too (a full state, e.g. to compare one step of two models).
  void SetState(double current_A, double speed_rad_per_s, double angle_rad) {
    Reset(angle_rad, speed_rad_per_s);
    motor_.mutable_state().x(0) = current_A;
  }

  double angle_rad() const { return motor_.state().angle_rad(); }
  double speed_rad_per_s() const { return motor_.state().speed_rad_per_s(); }
  double current_A() const { return motor_.state().current_A(); }
  double voltage_V() const { return voltage_V_; }
  bool stuck() const { return stuck_; }
  int32_t encoder_counts() const { return encoder_.counts(); }
  int64_t whole_sample_steps() const { return whole_sample_steps_; }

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
