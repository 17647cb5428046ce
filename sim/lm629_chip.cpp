#include "sim/lm629_chip.h"

#include <algorithm>

#include "lm629/commands.h"

namespace tvs::sim {
namespace {

using lm629::Lm629Command;

constexpr int64_t kNsPerSecond = 1'000'000'000;

// Interrupt flags live in status bits 1-6 (datasheet p21 Table 7).
constexpr uint8_t kFlagMask = static_cast<uint8_t>(lm629::kInterruptBitsMask);
// After reset every interrupt is enabled except the breakpoint (datasheet p14 RESET:
// "clears five of the six interrupt masks, only SBPA/SBPR is masked").
constexpr uint8_t kResetInterruptMask = kFlagMask & ~lm629::kStatusBreakpoint;

int64_t NsToClocksCeil(int64_t ns, int64_t clock_hz) {
  return (ns * clock_hz + kNsPerSecond - 1) / kNsPerSecond;
}

// Two's-complement 32-bit arithmetic, as the chip's registers do it.
int32_t WrapSub(int32_t a, int32_t b) {
  return static_cast<int32_t>(static_cast<uint32_t>(a) - static_cast<uint32_t>(b));
}

constexpr bool IsDefinedCommand(uint8_t code) {
  for (const lm629::CommandInfo& info : lm629::kCommandTable) {
    if (lm629::CommandCode(info.command) == code)
      return true;
  }
  return false;
}

}  // namespace

Lm629Chip::Lm629Chip(const Params& params)
    : params_(params),
      busy_clocks_(NsToClocksCeil(params.busy_ns, params.clock_hz)),
      reset_clocks_(NsToClocksCeil(params.reset_ns, params.clock_hz)) {
  BeginReset();  // power-up behaves like a hardware reset
}

// --- Per sample ---------------------------------------------------------------------------

int32_t Lm629Chip::CurrentRealPosition() const { return WrapSub(encoder_.counts, home_offset_); }

// Inline into Step() and AdvanceClocks(), its two callers: it is the chip's per-sample path.
[[gnu::always_inline]] inline void Lm629Chip::RunSample() {
  if (resetting_)
    return;
  const int32_t real = CurrentRealPosition();
  if (encoder_.index_pulse) {
    if (index_armed_) {
      index_position_ = WrapSub(encoder_.index_counts, home_offset_);
      flags_ |= lm629::kStatusIndexPulse;
      index_armed_ = false;
    }
    encoder_.index_pulse = false;  // consumed
  }
  real_velocity_ = static_cast<int16_t>(
      std::clamp<int32_t>(WrapSub(real, real_position_), INT16_MIN, INT16_MAX));
  real_position_ = real;
  // UNCERTAIN (docs/simulator.md point 5): wrap-around is flagged when the real position leaves the
  // valid range ±2^30 (edge-triggered; it re-arms when the position comes back inside).
  const bool in_range = real >= lm629::kMinPositionCounts && real <= lm629::kMaxPositionCounts;
  if (!in_range && real_in_range_)
    flags_ |= lm629::kStatusWrapAround;
  real_in_range_ = in_range;

  if (motor_off_) {
    // UNCERTAIN (docs/simulator.md point 6): while off, the desired position follows the real one
    // and the integrator is held at 0, so STT turns the motor back on without a jump.
    trajectory_.HoldAt(real);
    filter_.Step(real, real);  // still performs a pending UDF transfer
    filter_.ClearHistory();
    output_ = Lm629MotorOutput{};
    return;
  }

  const int32_t desired_before = trajectory_.desired_position();
  const bool was_on_target = trajectory_.on_target();
  trajectory_.Step();
  const int32_t desired = trajectory_.desired_position();
  if (!was_on_target && trajectory_.on_target())
    flags_ |= lm629::kStatusTrajectoryComplete;

  // UNCERTAIN (docs/simulator.md point 5): the breakpoint compares against the desired position and
  // fires once when the desired position reaches or crosses it.
  if (breakpoint_armed_) {
    const bool reached = desired == breakpoint_ ||
                         (desired_before < breakpoint_ && desired > breakpoint_) ||
                         (desired_before > breakpoint_ && desired < breakpoint_);
    if (reached) {
      flags_ |= lm629::kStatusBreakpoint;
      breakpoint_armed_ = false;
    }
  }

  const int16_t u = filter_.Step(desired, real);
  const int32_t e = filter_.position_error();
  // |e| > threshold (datasheet p16). With the reset threshold 7FFFh only a saturated
  // error of −32768 trips it.
  if ((e < 0 ? -e : e) > error_threshold_) {
    flags_ |= lm629::kStatusPositionError;
    if (stop_on_error_) {
      TurnMotorOff();
      return;
    }
  }
  output_ = PwmFromFilterOutput(u);
}

// --- Time ---------------------------------------------------------------------------------

void Lm629Chip::Advance(int64_t ns) {
  if (ns <= 0)
    return;
  // ns * clock_hz stays far below 2^63 for any step a caller makes (hours at 8 MHz).
  const int64_t scaled = sub_clock_ + ns * params_.clock_hz;
  sub_clock_ = scaled % kNsPerSecond;
  AdvanceClocks(scaled / kNsPerSecond);
}

// One sample boundary: the clock jumps to it, a finished reset ends, the sample runs.
[[gnu::always_inline]] inline void Lm629Chip::RunBoundary() {
  clock_ = next_sample_clock_;
  if (resetting_ && clock_ >= reset_done_clock_)
    resetting_ = false;
  RunSample();
  ++samples_;
  next_sample_clock_ += kClocksPerSample;
}

// AdvanceClocks(next_sample_clock_ - clock_) without its loop: exactly one boundary.
void Lm629Chip::Step() { RunBoundary(); }

void Lm629Chip::AdvanceClocks(int64_t clocks) {
  const int64_t target = clock_ + clocks;
  while (next_sample_clock_ <= target)
    RunBoundary();
  clock_ = target;
  if (resetting_ && clock_ >= reset_done_clock_)
    resetting_ = false;
}

// --- Reset --------------------------------------------------------------------------------

void Lm629Chip::HardwareReset() { BeginReset(); }

void Lm629Chip::BeginReset() {
  ApplyResetState();
  resetting_ = true;
  reset_done_clock_ = clock_ + reset_clocks_;
  busy_until_clock_ = clock_;
}

// Datasheet p14 (RESET). UNCERTAIN extras (docs/simulator.md, UNCERTAIN point 9): the
// error threshold becomes 7FFFh (as if LPEI 7FFFh) and ds = 0.
void Lm629Chip::ApplyResetState() {
  AbandonCommand();
  io_buffer_ = 0;
  flags_ = lm629::kStatusTrajectoryComplete;  // motor off => trajectory complete: 84h
  interrupt_mask_ = kResetInterruptMask;
  motor_off_ = true;
  stop_on_error_ = false;
  eight_bit_ = true;
  error_threshold_ = lm629::kMaxPositionErrorThreshold;
  breakpoint_armed_ = false;
  breakpoint_ = 0;
  index_armed_ = false;
  index_position_ = 0;
  home_offset_ = encoder_.counts;  // "defines the current position as home"
  real_position_ = 0;
  real_velocity_ = 0;
  real_in_range_ = true;
  trajectory_.Reset();
  filter_.Reset();
  output_ = Lm629MotorOutput{};
}

void Lm629Chip::TurnMotorOff() {
  motor_off_ = true;
  flags_ |= lm629::kStatusTrajectoryComplete;  // status bit 2 = on target OR motor off
  trajectory_.HoldAt(CurrentRealPosition());
  filter_.ClearHistory();
  output_ = Lm629MotorOutput{};
}

// --- Host port ----------------------------------------------------------------------------

uint8_t Lm629Chip::ReadStatusByte() const {
  if (resetting_)
    return 0x00;  // reads 00h right after RST (LM629 datasheet p14)
  return static_cast<uint8_t>((motor_off_ ? lm629::kStatusMotorOff : 0) | flags_ |
                              (busy() ? lm629::kStatusBusy : 0));
}

uint16_t Lm629Chip::signals() const {
  const uint16_t control = trajectory_.buffered_control_word();
  uint16_t s = static_cast<uint16_t>((motor_off_ ? lm629::kStatusMotorOff : 0) | flags_);
  if (index_armed_)
    s |= lm629::kSignalAcquireNextIndex;
  if (eight_bit_)
    s |= lm629::kSignalEightBitOutput;
  if (stop_on_error_)
    s |= lm629::kSignalStopOnPositionError;
  if (trajectory_.on_target())
    s |= lm629::kSignalOnTarget;
  // UNCERTAIN: bits 11/12 report the last LTRJ word ("set/cleared by LTRJ", p23).
  if (control & lm629::kTrajVelocityMode)
    s |= lm629::kSignalVelocityMode;
  if (control & lm629::kTrajForwardDirection)
    s |= lm629::kSignalForwardDirection;
  if (filter_.update_pending())
    s |= lm629::kSignalUpdateFilterPending;
  if (trajectory_.acceleration_loaded())
    s |= lm629::kSignalAccelerationLoaded;
  if (host_interrupt())
    s |= lm629::kSignalHostInterrupt;
  return s;
}

void Lm629Chip::SetBusy() { busy_until_clock_ = clock_ + busy_clocks_; }

void Lm629Chip::CommandError() { flags_ |= lm629::kStatusCommandError; }

void Lm629Chip::AbandonCommand() {
  expect_ = Expect::kNothing;
  slot_count_ = 0;
  slot_index_ = 0;
  have_high_byte_ = false;
  read_byte_index_ = 0;
}

void Lm629Chip::WriteCommandByte(uint8_t code) {
  if (resetting_ || busy())
    return;  // ignored while busy (datasheet p22)
  ExecuteCommand(code);
}

void Lm629Chip::ExecuteCommand(uint8_t code) {
  // UNCERTAIN: a command byte abandons an unfinished data transfer without an error.
  AbandonCommand();
  command_ = code;
  SetBusy();
  if (!IsDefinedCommand(code)) {
    CommandError();  // UNCERTAIN (docs/simulator.md point 10): undefined codes raise command error
    return;
  }
  auto read = [this](uint16_t w0, uint16_t w1, int words) {
    read_words_ = {w0, w1};
    for (int i = 0; i < words; ++i)
      PushSlot(Slot::kRead);
    expect_ = Expect::kRead;
  };
  auto read_long = [&read](int32_t v) {
    const uint32_t u = static_cast<uint32_t>(v);
    read(static_cast<uint16_t>(u >> 16), static_cast<uint16_t>(u), 2);
  };
  auto write = [this](Slot first, Slot second, int words) {
    PushSlot(first);
    if (words == 2)
      PushSlot(second);
    expect_ = Expect::kWrite;
  };
  switch (static_cast<Lm629Command>(code)) {
    case Lm629Command::kReset:
      BeginReset();
      return;
    case Lm629Command::kStartMotion:
      switch (trajectory_.Start()) {
        case Lm629Trajectory::StartResult::kRejectedAccelerationChange:
          CommandError();
          break;
        case Lm629Trajectory::StartResult::kMotorOff:
          TurnMotorOff();
          break;
        case Lm629Trajectory::StartResult::kStarted:
          motor_off_ = false;  // UNCERTAIN (docs/simulator.md point 6): STT turns the motor back on
          break;
      }
      return;
    case Lm629Command::kDefineHome: {
      const int32_t real = CurrentRealPosition();
      home_offset_ = encoder_.counts;
      trajectory_.ShiftOrigin(real);
      real_position_ = WrapSub(real_position_, real);
      return;
    }
    case Lm629Command::kSetIndexPosition:
      index_armed_ = true;
      return;
    case Lm629Command::kUpdateFilter:
      filter_.Update();
      return;
    case Lm629Command::kPort8:
      eight_bit_ = true;
      return;
    case Lm629Command::kPort12:
      eight_bit_ = false;  // LM629: only the signal bit changes; the PWM stays 8-bit
      return;
    case Lm629Command::kReadDesiredVelocity:
      read_long(trajectory_.desired_velocity());
      return;
    case Lm629Command::kReadDesiredPosition:
      read_long(trajectory_.desired_position());
      return;
    case Lm629Command::kReadIndexPosition:
      read_long(index_position_);
      return;
    case Lm629Command::kReadRealPosition:
      read_long(CurrentRealPosition());  // the decoder counts continuously
      return;
    case Lm629Command::kReadRealVelocity:
      read(static_cast<uint16_t>(real_velocity_), 0, 1);
      return;
    case Lm629Command::kReadSignals:
      read(signals(), 0, 1);
      return;
    case Lm629Command::kReadIntegrationSum:
      read(static_cast<uint16_t>(filter_.integration_term()), 0, 1);
      return;
    case Lm629Command::kLoadPositionErrorForStop:
      stop_on_error_ = true;
      write(Slot::kThreshold, Slot::kThreshold, 1);
      return;
    case Lm629Command::kLoadPositionErrorForInterrupt:
      stop_on_error_ = false;
      write(Slot::kThreshold, Slot::kThreshold, 1);
      return;
    case Lm629Command::kMaskInterrupts:
      write(Slot::kMask, Slot::kMask, 1);
      return;
    case Lm629Command::kResetInterrupts:
      write(Slot::kResetFlags, Slot::kResetFlags, 1);
      return;
    case Lm629Command::kLoadFilter:
      write(Slot::kFilterControl, Slot::kFilterControl, 1);
      return;
    case Lm629Command::kLoadTrajectory:
      write(Slot::kTrajectoryControl, Slot::kTrajectoryControl, 1);
      return;
    case Lm629Command::kSetBreakpointAbsolute:
    case Lm629Command::kSetBreakpointRelative:
      write(Slot::kBreakpointHigh, Slot::kBreakpointLow, 2);
      return;
  }
}

void Lm629Chip::WriteDataByte(uint8_t byte) {
  if (resetting_ || busy())
    return;  // ignored while busy (datasheet p22)
  if (expect_ != Expect::kWrite) {
    CommandError();  // data written where none (or a read) was expected
    AbandonCommand();
    return;
  }
  if (!have_high_byte_) {  // high byte first; no busy between the two bytes of a word
    high_byte_ = byte;
    have_high_byte_ = true;
    return;
  }
  have_high_byte_ = false;
  ProcessWord(lm629::BytesToWord(high_byte_, byte));
  SetBusy();
}

uint8_t Lm629Chip::ReadDataByte() {
  if (resetting_ || busy())
    return io_buffer_;  // stale data, no error (datasheet p22)
  if (expect_ != Expect::kRead) {
    CommandError();  // data read where a write (or nothing) was expected
    AbandonCommand();
    return io_buffer_;
  }
  const uint16_t word = read_words_[static_cast<size_t>(read_byte_index_ / 2)];
  const uint8_t byte = (read_byte_index_ % 2 == 0) ? static_cast<uint8_t>(word >> 8)
                                                   : static_cast<uint8_t>(word & 0xFF);
  io_buffer_ = byte;
  ++read_byte_index_;
  if (read_byte_index_ % 2 == 0) {
    SetBusy();
    if (read_byte_index_ / 2 == slot_count_)
      expect_ = Expect::kNothing;
  }
  return byte;
}

void Lm629Chip::ProcessWord(uint16_t word) {
  const Slot slot = slots_[static_cast<size_t>(slot_index_++)];
  switch (slot) {
    case Slot::kFilterControl: {
      filter_.LoadControlWord(word);
      const auto control = lm629::FilterControlWord::FromWord(word);
      if (control.loads_kp())
        PushSlot(Slot::kKp);
      if (control.loads_ki())
        PushSlot(Slot::kKi);
      if (control.loads_kd())
        PushSlot(Slot::kKd);
      if (control.loads_il())
        PushSlot(Slot::kIl);
      break;
    }
    case Slot::kKp:
      filter_.LoadKp(word);
      break;
    case Slot::kKi:
      filter_.LoadKi(word);
      break;
    case Slot::kKd:
      filter_.LoadKd(word);
      break;
    case Slot::kIl:
      filter_.LoadIl(word);
      break;
    case Slot::kTrajectoryControl: {
      trajectory_.LoadControlWord(word);
      const auto control = lm629::TrajectoryControlWord::FromWord(word);
      if (control.loads_acceleration()) {
        PushSlot(Slot::kAccelerationHigh);
        PushSlot(Slot::kAccelerationLow);
      }
      if (control.loads_velocity()) {
        PushSlot(Slot::kVelocityHigh);
        PushSlot(Slot::kVelocityLow);
      }
      if (control.loads_position()) {
        PushSlot(Slot::kPositionHigh);
        PushSlot(Slot::kPositionLow);
      }
      break;
    }
    case Slot::kAccelerationHigh:
    case Slot::kVelocityHigh:
    case Slot::kPositionHigh:
    case Slot::kBreakpointHigh:
      high_word_ = word;
      break;
    case Slot::kAccelerationLow:
      trajectory_.LoadAcceleration(lm629::WordsToLong(high_word_, word));
      break;
    case Slot::kVelocityLow:
      trajectory_.LoadVelocity(lm629::WordsToLong(high_word_, word));
      break;
    case Slot::kPositionLow:
      trajectory_.LoadPosition(static_cast<int32_t>(lm629::WordsToLong(high_word_, word)));
      break;
    case Slot::kBreakpointLow: {
      const auto value = static_cast<int32_t>(lm629::WordsToLong(high_word_, word));
      // SBPR: relative to the current commanded target position (MEN lm628.h; datasheet SBPR).
      breakpoint_ = command_ == lm629::CommandCode(Lm629Command::kSetBreakpointRelative)
                        ? static_cast<int32_t>(static_cast<uint32_t>(value) +
                                               static_cast<uint32_t>(trajectory_.target_position()))
                        : value;
      breakpoint_armed_ = true;
      break;
    }
    case Slot::kThreshold:
      error_threshold_ = word;
      break;
    case Slot::kMask:
      interrupt_mask_ = static_cast<uint8_t>(word & kFlagMask);
      break;
    case Slot::kResetFlags:
      flags_ = static_cast<uint8_t>(flags_ & word & kFlagMask);  // 0 bits clear
      break;
    case Slot::kRead:
      break;  // not reachable: writes are refused while a read is expected
  }
  if (slot_index_ == slot_count_)
    expect_ = Expect::kNothing;
}

// --- lm629::Lm629Port ---------------------------------------------------------------------

Result<void, lm629::Lm629Error> Lm629Chip::DoWriteCommand(uint8_t code) {
  Advance(params_.port_access_ns);
  WriteCommandByte(code);
  return {};
}

Result<void, lm629::Lm629Error> Lm629Chip::DoWriteData(uint8_t byte) {
  Advance(params_.port_access_ns);
  WriteDataByte(byte);
  return {};
}

Result<uint8_t, lm629::Lm629Error> Lm629Chip::DoReadData() {
  Advance(params_.port_access_ns);
  return ReadDataByte();
}

Result<uint8_t, lm629::Lm629Error> Lm629Chip::DoReadStatus() {
  Advance(params_.port_access_ns);
  return ReadStatusByte();
}

}  // namespace tvs::sim
