#include "sim/axis.h"

#include "protocol/result.h"

namespace tvs::sim {

namespace {
constexpr int64_t kNsPerSecond = 1'000'000'000;
}  // namespace

Lm629Chip::Params SimAxis::ChipParams(const Params& params) {
  Lm629Chip::Params chip = params.chip;
  // The axis port advances chip and plant together; the chip advancing itself on an access
  // would run samples without the plant.
  chip.port_access_ns = 0;
  return chip;
}

SimAxis::SimAxis(const Params& params)
    : params_(params),
      chip_(ChipParams(params)),
      plant_(params.plant),
      port_(*this),
      sample_period_s_(static_cast<double>(Lm629Chip::kClocksPerSample) /
                       static_cast<double>(params.chip.clock_hz)),
      sample_period_ns_(Lm629Chip::kClocksPerSample * kNsPerSecond / params.chip.clock_hz) {
  GW_CHECK(params_.bus_cycle_ns > 0);
  GW_CHECK(sample_period_ns_ > 0);
  const int32_t counts = plant_.encoder_counts();
  chip_.SetEncoder({counts, false, 0});
}

int64_t SimAxis::time_ns() const { return chip_.clock() * kNsPerSecond / params_.chip.clock_hz; }

void SimAxis::AfterChipSample() {
  const Lm629MotorOutput& out = chip_.output();
  const PlantOutput plant_out =
      plant_.Step(sample_period_s_, PwmInput{out.motor_off, out.negative, out.magnitude});
  chip_.SetEncoder({plant_out.encoder_counts,
                    plant_out.index_counts.has_value(),
                    plant_out.index_counts.value_or(0)});
  if (hook_) {
    hook_(AxisSample{
        // Sample n runs at clock n·2048 (the first at 2048), so the plant now stands at
        // (n + 1)·2048 clocks.
        .time_ns = (chip_.samples() + 1) * Lm629Chip::kClocksPerSample * kNsPerSecond /
                   params_.chip.clock_hz,
        .sample_index = chip_.samples(),
        .encoder_counts = plant_out.encoder_counts,
        .angle_rad = plant_.angle_rad(),
        .speed_rad_per_s = plant_.speed_rad_per_s(),
        .pwm_signed_magnitude = out.SignedMagnitude(),
        .motor_off = out.motor_off,
        .current_A = plant_.current_A(),
    });
  }
}

void SimAxis::StepSample() {
  chip_.Step();
  AfterChipSample();
}

void SimAxis::StepSamples(int64_t count) {
  for (int64_t k = 0; k < count; ++k) {
    StepSample();
  }
}

void SimAxis::Advance(int64_t duration_ns) {
  // A chunk no longer than one sample period crosses at most one sample boundary, so the
  // plant always runs between two chip samples.
  while (duration_ns > 0) {
    const int64_t chunk = duration_ns < sample_period_ns_ ? duration_ns : sample_period_ns_;
    const int64_t before = chip_.samples();
    chip_.Advance(chunk);
    if (chip_.samples() != before) {
      AfterChipSample();
    }
    duration_ns -= chunk;
  }
}

// ---- Host port: time first, then the bus cycle (as Lm629Chip's own port_access_ns does).

Result<void, lm629::Lm629Error> SimAxis::AxisPort::DoWriteCommand(uint8_t code) {
  axis_.Advance(axis_.params_.bus_cycle_ns);
  if (code == lm629::CommandCode(lm629::Lm629Command::kStartMotion)) {
    axis_.last_start_command_ns_ = axis_.time_ns();
  }
  axis_.chip_.WriteCommandByte(code);
  return {};
}

Result<void, lm629::Lm629Error> SimAxis::AxisPort::DoWriteData(uint8_t byte) {
  axis_.Advance(axis_.params_.bus_cycle_ns);
  axis_.chip_.WriteDataByte(byte);
  return {};
}

Result<uint8_t, lm629::Lm629Error> SimAxis::AxisPort::DoReadData() {
  axis_.Advance(axis_.params_.bus_cycle_ns);
  return axis_.chip_.ReadDataByte();
}

Result<uint8_t, lm629::Lm629Error> SimAxis::AxisPort::DoReadStatus() {
  axis_.Advance(axis_.params_.bus_cycle_ns);
  return axis_.chip_.ReadStatusByte();
}

}  // namespace tvs::sim
