// sim::Lm629Chip: a byte-level model of the LM629 precision motion controller, seen from
// its host port (TI datasheet SNVS781C). It implements lm629::Lm629Port,
// so the host driver runs against it unchanged (docs/architecture.md: the simulator implements the
// hardware's seams).
//
// Time is an input: the chip's clock advances only in Advance(ns) and Step() (and, if
// Params::port_access_ns > 0, by that much on each port access, which the caller opts into
// to model the host's bus-cycle time so a busy-polling driver sees busy clear). One sample
// period is 2048 clocks: 256 µs at 8 MHz, 341.33 µs at 6 MHz (datasheet Table 1).
//
// Each sample (docs/simulator.md "One sample, in order"): real position from the encoder input (and
// index capture), trajectory step, breakpoint check, PID filter, excessive-error check, output.
// Per-sample work is allocation-free.
//
// The plant interface is two plain structs (sim/lm629_io.h): SetEncoder() before a sample,
// output() after it.
//
// Every point the datasheet leaves UNCERTAIN that the chip decides is listed, with the
// test that pins it, in docs/simulator.md "The LM629 chip model".
#pragma once

#include <array>
#include <cstdint>

#include "lm629/port.h"
#include "sim/lm629_filter.h"
#include "sim/lm629_io.h"
#include "sim/lm629_trajectory.h"

namespace tvs::sim {

class Lm629Chip final : public lm629::Lm629Port {
 public:
  struct Params {
    /// Input clock: 8 MHz (-8 parts) or 6 MHz (-6 parts), datasheet p3.
    int64_t clock_hz = 8'000'000;
    /// Busy time after a command byte and after each data word: "typically 15-25 µs,
    /// never more than 100 µs" (datasheet busy bit). 20 µs = 160 clocks at 8 MHz.
    int64_t busy_ns = 20'000;
    /// Reset duration (RESET command or RST pin): datasheet "< 1.5 ms". The status byte
    /// reads 00h during it and 84h afterwards.
    int64_t reset_ns = 1'000'000;
    /// Chip time each port access costs (0 = accesses take no time).
    int64_t port_access_ns = 0;
  };

  /// Sample period in clocks (datasheet Table 1: 2048/fCLK).
  static constexpr int64_t kClocksPerSample = 2048;

  /// Powers up: a hardware reset is in progress (status 00h for Params::reset_ns).
  Lm629Chip() : Lm629Chip(Params{}) {}
  explicit Lm629Chip(const Params& params);

  // --- Host port, one bus cycle per call --------------------------------------------------
  /// PS low, WR strobe. Ignored while busy or resetting. An undefined code sets the
  /// command-error flag.
  void WriteCommandByte(uint8_t code);
  /// PS high, WR strobe. Ignored while busy or resetting. Command error (and the byte is
  /// dropped, the pending command abandoned) if no data write is expected.
  void WriteDataByte(uint8_t byte);
  /// PS high, RD strobe. While busy (or resetting): returns the stale I/O buffer and
  /// changes nothing. Command error (stale byte returned, pending command abandoned) if
  /// no data read is expected.
  uint8_t ReadDataByte();
  /// RDSTAT (PS low, RD strobe): always allowed. 00h while a reset is in progress.
  uint8_t ReadStatusByte() const;
  /// RST pin pulsed (low >= 8 clocks) and released now: same as the RESET command.
  void HardwareReset();

  // --- Time -------------------------------------------------------------------------------
  /// Advances the chip clock by `ns`, running every sample whose boundary is reached
  /// (with the last SetEncoder() input). Sub-clock remainders are carried, so many small
  /// calls add up exactly.
  void Advance(int64_t ns);
  /// Advances to the next sample boundary and runs exactly that one sample.
  void Step();
  /// Clocks until the next sample runs (1..2048).
  int64_t clocks_until_sample() const { return next_sample_clock_ - clock_; }
  int64_t clock() const { return clock_; }
  /// Sample periods elapsed since power-up (those inside a reset run nothing).
  int64_t samples() const { return samples_; }

  // --- Plant interface --------------------------------------------------------------------
  /// The encoder state for the next sample. An index pulse is consumed by that sample.
  void SetEncoder(const Lm629EncoderInput& input) { encoder_ = input; }
  /// The PWM outputs as of the last sample (or reset).
  const Lm629MotorOutput& output() const { return output_; }

  // --- Observers (tests, diagnostics; the host sees these only through the port) ----------
  /// HI pin (active high): some flag in status bits 1-6 is set and enabled by MSKI.
  bool host_interrupt() const { return (flags_ & interrupt_mask_) != 0; }
  uint16_t signals() const;
  int32_t real_position() const { return real_position_; }
  int32_t desired_position() const { return trajectory_.desired_position(); }
  bool resetting() const { return resetting_; }
  bool busy() const { return clock_ < busy_until_clock_; }
  const Lm629Trajectory& trajectory() const { return trajectory_; }
  const Lm629Filter& filter() const { return filter_; }
  const Params& params() const { return params_; }

 private:
  // One 16-bit data word slot of the command in progress.
  enum class Slot : uint8_t {
    kFilterControl,
    kKp,
    kKi,
    kKd,
    kIl,
    kTrajectoryControl,
    kAccelerationHigh,
    kAccelerationLow,
    kVelocityHigh,
    kVelocityLow,
    kPositionHigh,
    kPositionLow,
    kBreakpointHigh,
    kBreakpointLow,
    kThreshold,
    kMask,
    kResetFlags,
    kRead,
  };
  enum class Expect : uint8_t { kNothing, kWrite, kRead };

  // lm629::Lm629Port
  Result<void, lm629::Lm629Error> DoWriteCommand(uint8_t code) override;
  Result<void, lm629::Lm629Error> DoWriteData(uint8_t byte) override;
  Result<uint8_t, lm629::Lm629Error> DoReadData() override;
  Result<uint8_t, lm629::Lm629Error> DoReadStatus() override;

  void AdvanceClocks(int64_t clocks);
  void RunSample();
  void RunBoundary();
  void BeginReset();
  void ApplyResetState();
  void SetBusy();
  void CommandError();
  void AbandonCommand();
  void ExecuteCommand(uint8_t code);
  void ProcessWord(uint16_t word);
  void PushSlot(Slot slot) { slots_[slot_count_++] = slot; }
  void TurnMotorOff();
  int32_t CurrentRealPosition() const;

  Params params_;
  int64_t busy_clocks_;
  int64_t reset_clocks_;

  // Time.
  int64_t clock_ = 0;
  int64_t sub_clock_ = 0;  // remainder of ns * clock_hz not yet a whole clock (< 1e9)
  int64_t next_sample_clock_ = kClocksPerSample;
  int64_t samples_ = 0;
  int64_t busy_until_clock_ = 0;
  int64_t reset_done_clock_ = 0;
  bool resetting_ = false;

  // Host port state machine.
  Expect expect_ = Expect::kNothing;
  uint8_t command_ = 0;
  std::array<Slot, 8> slots_{};
  int slot_count_ = 0;
  int slot_index_ = 0;
  bool have_high_byte_ = false;
  uint8_t high_byte_ = 0;
  uint16_t high_word_ = 0;                // first word of a 32-bit value being written
  std::array<uint16_t, 2> read_words_{};  // latched when the read command is written
  int read_byte_index_ = 0;
  uint8_t io_buffer_ = 0;  // last byte on the data bus: what a read while busy returns

  // Registers.
  uint8_t flags_ = 0;           // status bits 1-6 (latched interrupt conditions)
  uint8_t interrupt_mask_ = 0;  // MSKI: bits 1-6
  bool motor_off_ = true;
  bool stop_on_error_ = false;  // LPES (signals bit 9)
  bool eight_bit_ = true;       // PORT8 (signals bit 8)
  uint16_t error_threshold_ = 0x7FFF;
  bool breakpoint_armed_ = false;
  int32_t breakpoint_ = 0;
  bool index_armed_ = false;  // SIP (signals bit 0)
  int32_t index_position_ = 0;
  int32_t home_offset_ = 0;  // encoder count that is position 0
  int32_t real_position_ = 0;
  int16_t real_velocity_ = 0;  // counts/sample, last sample
  bool real_in_range_ = true;  // for the wrap-around edge

  Lm629EncoderInput encoder_;
  Lm629MotorOutput output_;
  Lm629Trajectory trajectory_;
  Lm629Filter filter_;
};

}  // namespace tvs::sim
