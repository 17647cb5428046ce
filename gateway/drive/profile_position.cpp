// Profile position (1), docs/cia402.md "Profile position (1)": a set-point on the rising edge
// of controlword bit 4 (bit 5 change immediately, bit 6 relative), acknowledged (bit 12) once
// the chip accepted the LTRJ + STT batch, target reached (bit 10) once a later snapshot shows
// trajectory complete AND the position inside 0x6067 for 0x6068 ms.
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <memory>
#include <optional>

#include "gateway/drive/cia402.h"
#include "gateway/drive/drive.h"
#include "gateway/drive/mode.h"
#include "lm629/operations.h"
#include "protocol/canopen/emcy.h"

namespace tvs::gateway {
namespace {

class ProfilePositionMode final : public DriveMode {
 public:
  explicit ProfilePositionMode(ModeContext& ctx) : ctx_(ctx) {}

  void OnControlword(uint16_t cw, uint16_t previous_cw) override {
    const bool edge = (cw & kCwNewSetPoint) != 0 && (previous_cw & kCwNewSetPoint) == 0;
    if ((cw & kCwNewSetPoint) == 0 && set_point_ack_ && !buffered_.has_value())
      set_point_ack_ = false;  // handshake: the master cleared bit 4 after seeing bit 12
    if (edge)
      StartSetPoint(cw);
  }

  void OnHalt() override {
    active_.reset();
    buffered_.reset();
    set_point_ack_ = false;
    target_reached_ = false;
  }
  // Choice (UNCERTAIN on EPOS): releasing halt does not resume the move.
  void OnHaltStopped() override { target_reached_ = true; }  // halted and standing still

  void OnTelemetry(const AxisTelemetry& t, int32_t position_user) override;

  void Reset() override {
    set_point_ack_ = false;
    set_point_in_flight_ = false;
    active_.reset();
    buffered_.reset();
    in_window_since_.reset();
    target_reached_ = false;
  }

  ModeBits Status(bool /*halted*/) const override {
    return ModeBits{
        .bit10 = target_reached_, .bit12 = set_point_ack_, .bit13 = ctx_.following_error()};
  }
  bool Moving() const override {
    return set_point_in_flight_ || (active_.has_value() && !target_reached_);
  }
  bool ReportsFollowingErrorInFault() const override { return true; }

 private:
  struct SetPoint {
    int32_t target_counts = 0;  // chip frame
    int32_t target_user = 0;    // 0x6064 frame
  };
  void StartSetPoint(uint16_t cw);
  void RunSetPoint(const SetPoint& sp);
  int32_t Get32(uint16_t index, uint8_t sub = 0) const {
    return ctx_.od().Get<int32_t>(index, sub);
  }

  ModeContext& ctx_;
  bool set_point_ack_ = false;
  bool set_point_in_flight_ = false;
  std::optional<SetPoint> active_;    // acknowledged set-point being tracked for bit 10
  std::optional<SetPoint> buffered_;  // bit 5 = 0 while moving: the one-slot buffer
  uint32_t active_after_sequence_ = 0;
  std::optional<TimePoint> in_window_since_;
  bool target_reached_ = false;
};

void ProfilePositionMode::StartSetPoint(uint16_t cw) {
  if (set_point_in_flight_ || (set_point_ack_ && buffered_.has_value()))
    return;  // buffer full: the edge is ignored (bit 12 stays 1)
  PositionFrame& frame = ctx_.frame();
  const int32_t target = Get32(0x607A);
  const bool relative = (cw & kCwRelative) != 0;
  const int64_t user = relative ? int64_t{frame.last_target_user} + target : int64_t{target};
  // Software limits first: nothing outside 0x607D reaches the chip.
  if (user < Get32(0x607D, 1) || user > Get32(0x607D, 2)) {
    ctx_.RaiseFault(kFaultSoftwareLimit, protocol::canopen::kErrDeviceProfile);
    return;
  }
  const auto counts = ctx_.units().PositionFromIncrements(user - frame.home_offset_applied);
  if (!counts.has_value()) {
    ctx_.RaiseFault(kFaultSoftwareLimit, protocol::canopen::kErrDeviceProfile);
    return;
  }
  SetPoint sp;
  sp.target_counts = *counts;
  sp.target_user = static_cast<int32_t>(user);
  const bool immediate = (cw & kCwChangeImmediately) != 0;
  if (!immediate && active_.has_value() && !target_reached_) {
    buffered_ = sp;  // one slot; started when the present move reaches its target
    set_point_ack_ = true;
    frame.last_target_user = sp.target_user;
    return;
  }
  RunSetPoint(sp);
}

void ProfilePositionMode::RunSetPoint(const SetPoint& sp) {
  auto acc = ProfileAccelerationWord(ctx_);
  auto vel = ctx_.units().VelocityWordFromRpm(ctx_.od().Get<uint32_t>(0x6081, 0));
  if (!acc.has_value() || !vel.has_value()) {
    ctx_.RaiseFault(kFaultCommandError, protocol::canopen::kErrManufacturer);
    return;
  }
  ChipTrajectory& chip = ctx_.chip();
  lm629::TrajectoryParams p;
  p.mode = lm629::TrajectoryMode::Position();
  // The chip refuses an acceleration change during a position-mode move (command error):
  // a changed 0x6083/0x6084 then waits for the next move from standstill.
  const bool moving = active_.has_value() && !target_reached_;
  // Datasheet p20: A must not exceed V; a slow move gets a gentler ramp (docs/cia402.md).
  const uint32_t acc_word = std::min(*acc, *vel);
  if (chip.setpoint_acceleration_word != acc_word &&
      (!moving || chip.acceleration_word == acc_word))
    p.acceleration = acc_word;
  if (chip.setpoint_velocity_word != *vel)
    p.velocity = *vel;
  p.position = sp.target_counts;
  const std::optional<lm629::BusBatch> b = MotionStartBatch(p);
  if (!b.has_value()) {
    ctx_.RaiseFault(kFaultCommandError, protocol::canopen::kErrManufacturer);
    return;
  }
  set_point_in_flight_ = true;
  target_reached_ = false;
  in_window_since_.reset();
  ctx_.frame().last_target_user = sp.target_user;
  const std::optional<uint32_t> acc_loaded = p.acceleration;
  const uint32_t vel_word = *vel;
  ctx_.Submit(*b, [this, sp, acc_loaded, vel_word](Result<lm629::BusReply, lm629::Lm629Error> r) {
    if (!set_point_in_flight_)
      return;  // superseded (halt, quick stop, fault, mode change)
    set_point_in_flight_ = false;
    ChipTrajectory& chip = ctx_.chip();
    const auto ok = CheckStart(r);
    if (!ok.has_value()) {
      chip.ForgetSetPoint();  // whether the chip took the LTRJ is unknown
      RaiseStartFault(ctx_, ok.error());
      return;
    }
    if (acc_loaded)
      chip.acceleration_word = acc_loaded;
    chip.setpoint_acceleration_word = chip.acceleration_word;
    chip.setpoint_velocity_word = vel_word;
    // The chip accepted the set-point: acknowledge (bit 12), track it for bit 10.
    set_point_ack_ = true;
    active_ = sp;
    const std::optional<AxisTelemetry> t = ctx_.telemetry();
    active_after_sequence_ = t ? t->sequence : 0;
    ctx_.StatusChanged();
  });
}

void ProfilePositionMode::OnTelemetry(const AxisTelemetry& t, int32_t position_user) {
  if (!active_.has_value() || target_reached_ || t.sequence <= active_after_sequence_)
    return;
  const bool complete = (t.status & lm629::kStatusTrajectoryComplete) != 0;
  const bool inside = std::llabs(int64_t{position_user} - active_->target_user) <=
                      int64_t{ctx_.od().Get<uint32_t>(0x6067, 0)};
  if (!complete || !inside) {
    in_window_since_.reset();
    return;
  }
  if (!in_window_since_)
    in_window_since_ = t.sampled_at;
  if (t.sampled_at - *in_window_since_ <
      std::chrono::milliseconds(ctx_.od().Get<uint16_t>(0x6068, 0)))
    return;
  target_reached_ = true;
  if ((ctx_.last_controlword() & kCwNewSetPoint) == 0 && !buffered_.has_value())
    set_point_ack_ = false;
  if (buffered_.has_value()) {
    const SetPoint next = *buffered_;
    buffered_.reset();
    set_point_ack_ = false;
    RunSetPoint(next);
  }
}

}  // namespace

std::unique_ptr<DriveMode> MakeProfilePositionMode(ModeContext& ctx) {
  return std::make_unique<ProfilePositionMode>(ctx);
}

}  // namespace tvs::gateway
