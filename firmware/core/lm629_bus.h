// LM629 host-port driver over the pin-level Hal: bus cycles, the busy-bit protocol and the
// hardware reset pulse (LM629 datasheet: bus cycles, busy bit, AC timing p3-4, RESET p14).
//
// Busy protocol (datasheet busy bit, as in every driver surveyed): read the status byte until busy
// (bit 0) is clear before writing a command byte and before each data word (write or read), never
// between the two bytes of one word, which go back to back high byte first.
//
// Freestanding C++14 (avr-g++ 5.4). Header-only: PinLm629Bus is a template.
#pragma once

#include <stdint.h>

#include "firmware/core/hal.h"

namespace tvs {
namespace firmware {

/// LM629 command codes the firmware issues itself (telemetry). Datasheet command table,
/// LM629 datasheet Table 2. The host-side command set lives in lm629/ (C++20, not usable on AVR).
enum class Lm629Command : uint8_t {
  kReadDesiredPosition = 0x08,  // RDDP, 4 bytes
  kReadRealPosition = 0x0A,     // RDRP, 4 bytes
  kReadRealVelocity = 0x0B,     // RDRV, 2 bytes
  kReadSignals = 0x0C,          // RDSIGS, 2 bytes
};

constexpr uint8_t kStatusBusy = 0x01;  ///< status byte bit 0 (LM629 datasheet p21)

/// Give up on the busy bit after this long. The datasheet bounds busy at 100 µs (typically
/// 15-25 µs, LM629 datasheet busy bit); drivers give up after ~150 µs (slgrobotics). UNCERTAIN
/// (no datasheet limit for the host side): 200 µs = twice the worst documented busy time, so
/// a slow but healthy chip is never reported busy, and a dead one costs at most 0.2 ms.
/// Tested: Lm629BusTest.StuckBusy_TimesOutAfter200usWithoutWriting.
constexpr uint32_t kBusyTimeoutUs = 200;

/// /RST low time. UNCERTAIN (LM629 datasheet AC timing p3-4, T6: the datasheet value was not
/// retrieved; drivers say >= 8 clock periods, i.e. 1 µs at 8 MHz, 1.33 µs at 6 MHz, and use
/// 1-12 µs). 10 µs leaves a wide margin at any clock and costs nothing next to the 1.5 ms the
/// reset itself takes. Tested: Lm629BusTest.PulseReset_HoldsRstLow10usThenStatusIsZero.
constexpr uint16_t kResetPulseUs = 10;

enum class BusStatus : uint8_t {
  kOk = 0,
  kBusyTimeout = 1,  ///< busy stayed set for kBusyTimeoutUs; nothing was transferred
};

/// The LM629 host-port operations the link handler needs, one chip index per call (the caller
/// checks it against the fitted chip count). Virtual at this level only: a few calls per data
/// word are cheap, while the pin-level work below stays statically dispatched (PinLm629Bus).
class Lm629Bus {
 public:
  /// Drives every control line to idle (/CS, /RD, /WR, /RST high, PS high) and releases D0-D7.
  /// Call once before any other method.
  void Init() { DoInit(); }

  /// RDSTAT: one status read (PS low), no busy wait; allowed even while busy (datasheet p21).
  uint8_t ReadStatus(uint8_t chip) { return DoReadStatus(chip); }

  /// Polls the status byte until busy is clear. *status gets the last status read.
  /// @returns kBusyTimeout if still busy after kBusyTimeoutUs.
  BusStatus WaitNotBusy(uint8_t chip, uint8_t* status) { return DoWaitNotBusy(chip, status); }

  /// Busy-waits, then writes a command byte (PS low). @returns kBusyTimeout (not written).
  BusStatus WriteCommand(uint8_t chip, uint8_t command) { return DoWriteCommand(chip, command); }
  /// Busy-waits, then writes one data word, high byte first. @returns kBusyTimeout (not written).
  BusStatus WriteWord(uint8_t chip, uint16_t word) { return DoWriteWord(chip, word); }
  /// Busy-waits, then reads one data word, high byte first. @returns kBusyTimeout (not read).
  BusStatus ReadWord(uint8_t chip, uint16_t* word) { return DoReadWord(chip, word); }
  /// Two words, high word first (32-bit registers, datasheet host interface).
  BusStatus ReadLong(uint8_t chip, uint32_t* value) {
    uint16_t hi = 0;
    uint16_t lo = 0;
    if (ReadWord(chip, &hi) != BusStatus::kOk || ReadWord(chip, &lo) != BusStatus::kOk) {
      return BusStatus::kBusyTimeout;
    }
    *value = (static_cast<uint32_t>(hi) << 16) | lo;
    return BusStatus::kOk;
  }

  /// Pulses /RST low for kResetPulseUs. The chip then needs < 1.5 ms before it answers 84h/C4h.
  void PulseReset(uint8_t chip) { DoPulseReset(chip); }

 protected:
  ~Lm629Bus() = default;

 private:
  virtual void DoInit() = 0;
  virtual uint8_t DoReadStatus(uint8_t chip) = 0;
  virtual BusStatus DoWaitNotBusy(uint8_t chip, uint8_t* status) = 0;
  virtual BusStatus DoWriteCommand(uint8_t chip, uint8_t command) = 0;
  virtual BusStatus DoWriteWord(uint8_t chip, uint16_t word) = 0;
  virtual BusStatus DoReadWord(uint8_t chip, uint16_t* word) = 0;
  virtual void DoPulseReset(uint8_t chip) = 0;
};

/// Bit-banged implementation over a pin-level Hal. A template on the concrete Hal type so that
/// the AVR build calls AvrHal's inline pin methods directly (one sbi/cbi/out/in each) instead of
/// a wrapper call plus a virtual dispatch per pin. Measured in simavr (firmware/simavr/): with
/// virtual pin calls an RDRP took 195 µs of bus time and a telemetry sample 724 µs per chip;
/// statically dispatched, 96 µs and 423 µs (with the model chip busy 20 µs after each access).
template <typename HalT>
class PinLm629Bus final : public Lm629Bus {
 public:
  explicit PinLm629Bus(HalT& hal) : hal_(hal) {}

 private:
  void DoInit() override {
    hal_.SetRdPin(true);
    hal_.SetWrPin(true);
    hal_.SetPsPin(true);
    for (uint8_t chip = 0; chip < protocol::link::kMaxChips; ++chip) {
      hal_.SetCsPin(chip, true);
      hal_.SetRstPin(chip, true);
    }
    hal_.SetDataBusOutput(false);
  }

  // Write cycle (datasheet bus cycles and AC timing): PS set before the strobe (T8 30 ns) and held
  // after it (T9); data driven before /WR falls, so it is valid long before the latching rising
  // edge (T15 50 ns); /WR low >= T14; after /WR rises the data is held (T16 120 ns) and the next
  // strobe waits (T18 120 ns): both covered by the trailing StrobeDelay().
  void WriteByte(uint8_t chip, bool ps_high, uint8_t value) {
    hal_.SetPsPin(ps_high);
    hal_.WriteDataBus(value);
    hal_.SetDataBusOutput(true);
    hal_.SetCsPin(chip, false);
    hal_.SetWrPin(false);
    hal_.StrobeDelay();
    hal_.SetWrPin(true);
    hal_.SetCsPin(chip, true);
    hal_.StrobeDelay();
    hal_.SetDataBusOutput(false);
  }

  // Read cycle: D0-D7 are inputs before /RD falls (no contention); data is sampled after T10
  // (180 ns); after /RD rises the chip may drive the bus for T12 (180 ns) and the next strobe
  // waits T17: the trailing StrobeDelay().
  uint8_t ReadByte(uint8_t chip, bool ps_high) {
    hal_.SetPsPin(ps_high);
    hal_.SetCsPin(chip, false);
    hal_.SetRdPin(false);
    hal_.StrobeDelay();
    const uint8_t value = hal_.ReadDataBus();
    hal_.SetRdPin(true);
    hal_.SetCsPin(chip, true);
    hal_.StrobeDelay();
    return value;
  }

  uint8_t DoReadStatus(uint8_t chip) override { return ReadByte(chip, false); }

  BusStatus DoWaitNotBusy(uint8_t chip, uint8_t* status) override {
    const uint32_t start_us = hal_.NowUs();
    for (;;) {
      const uint8_t s = ReadByte(chip, false);
      *status = s;
      if ((s & kStatusBusy) == 0) {
        return BusStatus::kOk;
      }
      // Checked after a read, so a chip that frees up just at the deadline still counts.
      if (static_cast<uint32_t>(hal_.NowUs() - start_us) > kBusyTimeoutUs) {
        return BusStatus::kBusyTimeout;
      }
    }
  }

  BusStatus DoWriteCommand(uint8_t chip, uint8_t command) override {
    uint8_t status = 0;
    if (DoWaitNotBusy(chip, &status) != BusStatus::kOk) {
      return BusStatus::kBusyTimeout;
    }
    WriteByte(chip, false, command);
    return BusStatus::kOk;
  }

  BusStatus DoWriteWord(uint8_t chip, uint16_t word) override {
    uint8_t status = 0;
    if (DoWaitNotBusy(chip, &status) != BusStatus::kOk) {
      return BusStatus::kBusyTimeout;
    }
    WriteByte(chip, true, static_cast<uint8_t>(word >> 8));
    WriteByte(chip, true, static_cast<uint8_t>(word & 0xFFu));
    return BusStatus::kOk;
  }

  BusStatus DoReadWord(uint8_t chip, uint16_t* word) override {
    uint8_t status = 0;
    if (DoWaitNotBusy(chip, &status) != BusStatus::kOk) {
      return BusStatus::kBusyTimeout;
    }
    const uint8_t hi = ReadByte(chip, true);
    const uint8_t lo = ReadByte(chip, true);
    *word = static_cast<uint16_t>((static_cast<uint16_t>(hi) << 8) | lo);
    return BusStatus::kOk;
  }

  void DoPulseReset(uint8_t chip) override {
    hal_.SetRstPin(chip, false);
    hal_.DelayUs(kResetPulseUs);
    hal_.SetRstPin(chip, true);
  }

  HalT& hal_;
};

}  // namespace firmware
}  // namespace tvs
