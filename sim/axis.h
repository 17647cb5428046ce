// sim::SimAxis: one simulated TVS axis — the byte-level LM629 model (sim/lm629_chip.h) closed
// around the H-bridge + DC motor + friction + encoder plant (sim/plant.h), on one time line.
//
// Per 256 µs chip sample k (docs/simulator.md "The paper's experiment"):
//   1. the chip runs sample k with the encoder state the plant reached at t_k;
//   2. the chip's PWM output (held until sample k+1) drives the plant over [t_k, t_k+1]
//      (with the plant's own sub-steps), which gives the encoder state for sample k+1;
//   3. the per-sample hook, if any, sees the state at t_k+1.
// So the plant is always one sample ahead of the chip clock; nothing the host does between two
// samples can change the output before the next sample, so this is exact, not an approximation.
//
// The host talks to the chip through port(): an lm629::Lm629Port that first advances the
// whole axis (chip AND plant) by Params::bus_cycle_ns, then performs the bus cycle. So the
// real lm629::Lm629Driver runs unchanged: its busy and reset polls see time pass, and because
// the driver bounds every poll loop (DriverConfig) no host transaction can spin forever.
#pragma once

#include <cstdint>
#include <functional>

#include "lm629/port.h"
#include "sim/lm629_chip.h"
#include "sim/plant.h"

namespace tvs::sim {

/// The axis state after one sample, as the per-sample hook sees it.
struct AxisSample {
  int64_t time_ns = 0;           // axis time at the end of the sample (t_k+1)
  int64_t sample_index = 0;      // k + 1: samples run since power-up
  int32_t encoder_counts = 0;    // raw quadrature count (chip home not subtracted)
  double angle_rad = 0.0;        // true shaft angle φ
  double speed_rad_per_s = 0.0;  // true shaft speed ω
  int pwm_signed_magnitude = 0;  // chip output held over the sample, −127..127
  bool motor_off = true;         // chip output "motor off" over the sample
  double current_A = 0.0;        // armature current at t_k+1
};

class SimAxis {
 public:
  struct Params {
    Lm629Chip::Params chip;  // chip.port_access_ns is ignored: the axis port accounts time
    PlantParams plant;
    /// Axis time each host bus cycle costs (the port advances chip and plant by it before
    /// the access). 1 µs is an Arduino Mega driving the LM629 port with digitalWrite-free
    /// port I/O plus a status read; it keeps the driver's poll limits (150 busy polls,
    /// 1500 reset polls) above the chip's 20 µs busy and 1 ms reset times. Must be > 0.
    int64_t bus_cycle_ns = 1'000;
  };

  using SampleHook = std::function<void(const AxisSample&)>;

  SimAxis() : SimAxis(Params{}) {}
  explicit SimAxis(const Params& params);
  SimAxis(const SimAxis&) = delete;
  SimAxis& operator=(const SimAxis&) = delete;

  /// Advances the axis by `duration_ns` (≥ 0): every chip sample whose boundary is reached
  /// runs, each followed by one plant sample. Sub-sample remainders are carried.
  void Advance(int64_t duration_ns);
  /// Advances to the next chip sample boundary and runs exactly that sample (and the plant
  /// over the following sample period). The fast path for whole-sample loops.
  void StepSample();
  /// Runs StepSample() `count` times.
  void StepSamples(int64_t count);

  /// Called after every sample with the new state (empty = none). Allocation-free per call
  /// if the callable is.
  void set_sample_hook(SampleHook hook) { hook_ = std::move(hook); }

  /// The host port: each bus cycle first advances the axis by Params::bus_cycle_ns.
  lm629::Lm629Port& port() { return port_; }

  /// Axis time since power-up (the chip's clock, in ns, rounded down).
  int64_t time_ns() const;
  /// Axis time of the most recent STT command byte written through port() (-1 if none):
  /// the start of a move, for positioning times.
  int64_t last_start_command_ns() const { return last_start_command_ns_; }
  int64_t sample_period_ns() const { return sample_period_ns_; }

  Lm629Chip& chip() { return chip_; }
  const Lm629Chip& chip() const { return chip_; }
  Plant& plant() { return plant_; }
  const Plant& plant() const { return plant_; }
  const Params& params() const { return params_; }

 private:
  class AxisPort final : public lm629::Lm629Port {
   public:
    explicit AxisPort(SimAxis& axis) : axis_(axis) {}

   private:
    Result<void, lm629::Lm629Error> DoWriteCommand(uint8_t code) override;
    Result<void, lm629::Lm629Error> DoWriteData(uint8_t byte) override;
    Result<uint8_t, lm629::Lm629Error> DoReadData() override;
    Result<uint8_t, lm629::Lm629Error> DoReadStatus() override;
    SimAxis& axis_;
  };

  static Lm629Chip::Params ChipParams(const Params& params);
  // The plant's part of a sample: chip output → plant over one sample → encoder → hook.
  void AfterChipSample();

  Params params_;
  Lm629Chip chip_;
  Plant plant_;
  AxisPort port_;
  SampleHook hook_;
  double sample_period_s_;
  int64_t sample_period_ns_;  // rounded down; Advance() chunks never exceed it
  int64_t last_start_command_ns_ = -1;
};

}  // namespace tvs::sim
