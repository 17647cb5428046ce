// Profile velocity (3), docs/cia402.md "Profile velocity (3)": 0x60FF (rpm, signed) runs on
// the LM629's velocity mode, applied at once when it differs from what the chip runs. Bit 10
// = |0x606C − 0x60FF| ≤ 0x606D for 0x606E ms (standing still once halted); bit 12 = speed 0.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <optional>

#include "gateway/drive/drive.h"
#include "gateway/drive/mode.h"
#include "lm629/operations.h"
#include "protocol/canopen/emcy.h"

namespace tvs::gateway {
namespace {

class ProfileVelocityMode final : public DriveMode {
 public:
  explicit ProfileVelocityMode(ModeContext& ctx) : ctx_(ctx) {}

  void OnEnter() override { dirty_ = true; }
  void OnEnabled() override { dirty_ = true; }
  // The value the chip already runs (ros2_canopen rewrites 0x60FF every 10 ms) changes
  // nothing: no batch, and the velocity window timer of bit 10 keeps running.
  void OnWrite(uint16_t index, std::span<const uint8_t> value) override {
    if (index == 0x60FF && !Runs(DecodeLe<int32_t>(value)))
      dirty_ = true;
  }
  void OnControlword(uint16_t, uint16_t) override {
    if (!Runs(ctx_.od().Get<int32_t>(0x60FF, 0)))
      dirty_ = true;
  }
  void OnHalt() override { halted_still_ = false; }
  void OnHaltReleased() override { dirty_ = true; }  // runs 0x60FF again
  void OnHaltStopped() override { halted_still_ = true; }
  void Tick() override {
    if (dirty_)
      StartVelocity();
  }
  void OnTelemetry(const AxisTelemetry& t, int32_t position_user) override;
  void OnChipStopped() override {
    running_ = false;
    running_rpm_.reset();
  }
  void Reset() override {
    running_ = false;
    running_rpm_.reset();
    in_window_ = false;
    window_since_.reset();
    halted_still_ = false;
  }

  ModeBits Status(bool halted) const override {
    const double window = ctx_.od().Get<uint16_t>(0x606D, 0);
    return ModeBits{.bit10 = halted ? halted_still_ : in_window_,
                    .bit12 = std::fabs(ctx_.velocity_actual_rpm()) <= window};
  }
  bool Moving() const override { return running_; }
  bool RunningVelocityRpm(double& rpm) const override {
    if (!running_ || !running_rpm_.has_value())
      return false;
    rpm = *running_rpm_;
    return true;
  }

 private:
  bool Runs(int32_t rpm) const {
    return running_rpm_.has_value() && *running_rpm_ == static_cast<double>(rpm);
  }
  void StartVelocity();

  ModeContext& ctx_;
  bool dirty_ = false;                 // 0x60FF must be (re)applied at the next Tick
  bool running_ = false;               // the chip runs a non-zero target velocity
  std::optional<double> running_rpm_;  // the target the chip was given (0 = stopping)
  bool in_window_ = false;
  std::optional<TimePoint> window_since_;
  bool halted_still_ = false;  // halted and standing still
};

void ProfileVelocityMode::StartVelocity() {
  dirty_ = false;
  const int32_t rpm = ctx_.od().Get<int32_t>(0x60FF, 0);
  auto cmd = ctx_.units().VelocityCommandFromRpm(static_cast<double>(rpm));
  auto acc = ProfileAccelerationWord(ctx_);
  if (!cmd.has_value() || !acc.has_value()) {
    ctx_.RaiseFault(kFaultCommandError, protocol::canopen::kErrManufacturer);
    return;
  }
  ChipTrajectory& chip = ctx_.chip();
  lm629::TrajectoryParams p;
  p.mode = lm629::TrajectoryMode::Velocity(cmd->direction);
  if (cmd->word == 0) {
    // Target 0: a smooth stop at the loaded acceleration (LTRJ would refuse V = 0 < A).
    p.stop = lm629::StopMode::kSmoothly;
  } else {
    // Datasheet p20: A must not exceed V; a slow target gets a gentler ramp (docs/cia402.md).
    p.acceleration = std::min(*acc, cmd->word);
    p.velocity = cmd->word;
  }
  const std::optional<lm629::BusBatch> b = MotionStartBatch(p);
  if (!b.has_value()) {
    ctx_.RaiseFault(kFaultCommandError, protocol::canopen::kErrManufacturer);
    return;
  }
  running_rpm_ = static_cast<double>(rpm);
  running_ = rpm != 0;
  chip.ForgetSetPoint();
  in_window_ = false;
  window_since_.reset();
  const uint32_t word = p.acceleration.value_or(chip.acceleration_word.value_or(0));
  ctx_.Submit(*b, [this, word](Result<lm629::BusReply, lm629::Lm629Error> r) {
    const auto ok = CheckStart(r);
    if (!ok.has_value()) {
      RaiseStartFault(ctx_, ok.error());
      return;
    }
    ctx_.chip().acceleration_word = word;
  });
}

void ProfileVelocityMode::OnTelemetry(const AxisTelemetry& t, int32_t position_user) {
  // The LM629's velocity mode has no position limit of its own.
  if (running_ && (position_user < ctx_.od().Get<int32_t>(0x607D, 1) ||
                   position_user > ctx_.od().Get<int32_t>(0x607D, 2))) {
    ctx_.RaiseFault(kFaultSoftwareLimit, protocol::canopen::kErrDeviceProfile);
    return;
  }
  const double target = running_rpm_.value_or(0.0);
  const bool inside =
      std::fabs(ctx_.velocity_actual_rpm() - target) <= ctx_.od().Get<uint16_t>(0x606D, 0);
  if (!inside) {
    window_since_.reset();
    in_window_ = false;
    return;
  }
  if (!window_since_)
    window_since_ = t.sampled_at;
  in_window_ = t.sampled_at - *window_since_ >=
               std::chrono::milliseconds(ctx_.od().Get<uint16_t>(0x606E, 0));
}

}  // namespace

std::unique_ptr<DriveMode> MakeProfileVelocityMode(ModeContext& ctx) {
  return std::make_unique<ProfileVelocityMode>(ctx);
}

}  // namespace tvs::gateway
