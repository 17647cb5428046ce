// Homing (6), docs/cia402.md "Homing (6)": methods 35/37 (the present position is home: DFH)
// and 33/34 (index pulse, negative/positive), started on the rising edge of bit 4. Statusword
// under mask 0x3400: 0x0400 not started, 0x0000 in progress, 0x1400 attained, 0x2400 error.
#include <algorithm>
#include <memory>
#include <optional>

#include "gateway/drive/cia402.h"
#include "gateway/drive/drive.h"
#include "gateway/drive/mode.h"
#include "lm629/operations.h"

namespace tvs::gateway {
namespace {

class HomingMode final : public DriveMode {
 public:
  explicit HomingMode(ModeContext& ctx) : ctx_(ctx) {}

  // Entering homing shows "not started" (bit 12 clear), never an earlier run's "attained":
  // with it a master's start/attained checks pass without homing (ros2_canopen).
  void OnEnter() override {
    if (state_ == State::kAttained)
      state_ = State::kIdle;
  }
  void OnControlword(uint16_t cw, uint16_t previous_cw) override {
    if ((cw & kCwNewSetPoint) != 0 && (previous_cw & kCwNewSetPoint) == 0)
      Start();
  }
  void OnTelemetry(const AxisTelemetry& t, int32_t) override {
    if (index_searching_ && t.sequence > index_search_after_sequence_ &&
        (t.status & lm629::kStatusIndexPulse) != 0)
      FinishIndexSearch();
  }
  // An interrupted run ends as not started; a finished one stays attained.
  void Reset() override {
    index_searching_ = false;
    if (state_ != State::kAttained)
      state_ = State::kIdle;
  }
  void OnResetApplication() override {
    index_searching_ = false;
    state_ = State::kIdle;
  }
  ModeBits Status(bool) const override {
    return ModeBits{.bit10 = state_ != State::kInProgress,
                    .bit12 = state_ == State::kAttained,
                    .bit13 = state_ == State::kError};
  }

 private:
  enum class State : uint8_t { kIdle, kInProgress, kAttained, kError };
  void Start();
  void StartIndexSearch(bool positive);
  void FinishIndexSearch();
  void Fail() {
    state_ = State::kError;
    ctx_.StatusChanged();
  }

  ModeContext& ctx_;
  State state_ = State::kIdle;
  bool index_searching_ = false;
  uint32_t index_search_after_sequence_ = 0;
};

// Methods 35 and 37: the present position is home. DFH zeroes the chip's counter; 0x6064
// then reads 0x607C there (0x6064 = chip counts + home offset; docs/cia402.md).
void HomingMode::Start() {
  state_ = State::kInProgress;
  ctx_.frame().referenced = false;
  const int8_t method = ctx_.od().Get<int8_t>(0x6098, 0);
  if (method == 33 || method == 34) {
    StartIndexSearch(method == 34);
    return;
  }
  ctx_.BeginOriginChange();  // DFH zeroes the chip's position counter
  ctx_.Submit(lm629::MakeSimpleCommandBatch(lm629::Lm629Command::kDefineHome),
              [this](Result<lm629::BusReply, lm629::Lm629Error> r) {
                ctx_.EndOriginChange();
                if (state_ != State::kInProgress)
                  return;
                if (!r.has_value()) {
                  Fail();
                  return;
                }
                PositionFrame& frame = ctx_.frame();
                frame.home_offset_applied = ctx_.od().Get<int32_t>(0x607C, 0);
                frame.last_target_user = frame.home_offset_applied;
                frame.referenced = true;
                state_ = State::kAttained;
                ctx_.StatusChanged();
              });
}

// Methods 33 (negative) and 34 (positive): run at the zero-search speed 0x6099:2 with the
// homing acceleration 0x609A until the chip latches the index (SIP; status bit 3), then stop
// smoothly and read the latched position (RDIP). The index becomes 0x607C in 0x6064; the axis
// stays where the stop ramp ended (it does not move back onto the index: choice).
void HomingMode::StartIndexSearch(bool positive) {
  auto vel = ctx_.units().VelocityWordFromRpm(ctx_.od().Get<uint32_t>(0x6099, 2));
  auto acc = ctx_.units().AccelerationWordFromRpmPerS(ctx_.od().Get<uint32_t>(0x609A, 0));
  if (!vel.has_value() || !acc.has_value()) {
    state_ = State::kError;
    return;
  }
  lm629::InterruptSet clear;
  clear.index_pulse = true;
  clear.command_error = true;
  clear.trajectory_complete = true;
  lm629::BusBatch b = lm629::MakeResetInterruptsBatch(clear);
  b.Append(lm629::MakeSimpleCommandBatch(lm629::Lm629Command::kSetIndexPosition));
  lm629::TrajectoryParams p;
  p.mode = lm629::TrajectoryMode::Velocity(positive ? lm629::Direction::kForward
                                                    : lm629::Direction::kReverse);
  p.acceleration = std::min(*acc, *vel);
  p.velocity = *vel;
  auto start = lm629::MakeLoadAndStartBatch(p);
  if (!start.has_value()) {
    state_ = State::kError;
    return;
  }
  b.Append(*start);
  ChipTrajectory& chip = ctx_.chip();
  chip.acceleration_word = p.acceleration;
  chip.ForgetSetPoint();
  ctx_.Submit(b, [this](Result<lm629::BusReply, lm629::Lm629Error> r) {
    if (state_ != State::kInProgress)
      return;
    if (!CheckStart(r).has_value()) {
      Fail();
      return;
    }
    const std::optional<AxisTelemetry> t = ctx_.telemetry();
    index_search_after_sequence_ = t ? t->sequence : 0;
    index_searching_ = true;
  });
}

void HomingMode::FinishIndexSearch() {
  index_searching_ = false;
  lm629::TrajectoryParams p;
  p.stop = lm629::StopMode::kSmoothly;
  auto stop = lm629::MakeLoadAndStartBatch(p);
  GW_CHECK(stop.has_value());
  lm629::BusBatch b = *stop;
  b.Append(lm629::MakeReadBatch(lm629::Lm629Command::kReadIndexPosition));
  ctx_.Submit(b, [this](Result<lm629::BusReply, lm629::Lm629Error> r) {
    if (state_ != State::kInProgress)
      return;
    if (!r.has_value() || r->size() != 5) {
      Fail();
      return;
    }
    const auto index = lm629::DecodePositionReply(r->bytes().subspan(1, 4));
    if (!index.has_value()) {
      Fail();
      return;
    }
    PositionFrame& frame = ctx_.frame();
    frame.home_offset_applied = ctx_.od().Get<int32_t>(0x607C, 0) - *index;
    frame.last_target_user = ctx_.od().Get<int32_t>(0x607C, 0);
    frame.referenced = true;
    state_ = State::kAttained;
    ctx_.StatusChanged();
  });
}

}  // namespace

std::unique_ptr<DriveMode> MakeHomingMode(ModeContext& ctx) {
  return std::make_unique<HomingMode>(ctx);
}

}  // namespace tvs::gateway
