// The firmware's hardware seam: LM629 host-port pins, a microsecond clock and the UART
// (docs/firmware.md). firmware/avr/main.cpp implements it with direct port I/O; tests use
// FakeHal (fake_hal.h), which models the chip's host port at the pin level.
//
// Pin-level on purpose: the bus cycle ordering (PS before the strobe, data before WR rises, no
// poll between the two bytes of a word) is the firmware's job, so it lives in the core, where it
// is tested, and not in the platform code.
//
// Freestanding C++14 (avr-g++ 5.4): no heap, so no virtual destructor (a deleting destructor
// would need operator delete); the destructor is protected instead.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "protocol/link/messages.h"

namespace tvs {
namespace firmware {

class Hal {
 public:
  // ---- LM629 host port. Shared: D0-D7, /RD, /WR, PS. Per chip: /CS, /RST. `high` is the
  // electrical level: /CS, /RD, /WR, /RST are active low; PS low = command/status port, PS high
  // = data port (LM629 datasheet bus cycles). A chip index >= kMaxChips is ignored.

  /// true: the MCU drives D0-D7; false: D0-D7 are inputs (the chip may drive them).
  void SetDataBusOutput(bool output) { DoSetDataBusOutput(output); }
  void WriteDataBus(uint8_t value) { DoWriteDataBus(value); }
  uint8_t ReadDataBus() { return DoReadDataBus(); }
  void SetCsPin(uint8_t chip, bool high) {
    if (chip < protocol::link::kMaxChips) {
      DoSetCsPin(chip, high);
    }
  }
  void SetRdPin(bool high) { DoSetRdPin(high); }
  void SetWrPin(bool high) { DoSetWrPin(high); }
  void SetPsPin(bool high) { DoSetPsPin(high); }
  void SetRstPin(uint8_t chip, bool high) {
    if (chip < protocol::link::kMaxChips) {
      DoSetRstPin(chip, high);
    }
  }
  /// Waits at least 180 ns: the longest of the datasheet's strobe timings (T10 read access
  /// 180 ns, T12 bus float 180 ns, T14 WR pulse 100 ns, T16-T18 hold/recovery 120 ns).
  void StrobeDelay() { DoStrobeDelay(); }

  // ---- time
  /// Free-running microsecond clock; wraps every 2^32 µs (compare with unsigned differences).
  uint32_t NowUs() { return DoNowUs(); }
  void DelayUs(uint16_t us) { DoDelayUs(us); }

  // ---- UART to the host
  /// Non-blocking: false if no byte is waiting.
  bool UartRead(uint8_t* byte) { return DoUartRead(byte); }
  /// Queues bytes for sending; may block until there is room.
  void UartWrite(const uint8_t* data, size_t size) { DoUartWrite(data, size); }

 protected:
  ~Hal() = default;

 private:
  virtual void DoSetDataBusOutput(bool output) = 0;
  virtual void DoWriteDataBus(uint8_t value) = 0;
  virtual uint8_t DoReadDataBus() = 0;
  virtual void DoSetCsPin(uint8_t chip, bool high) = 0;
  virtual void DoSetRdPin(bool high) = 0;
  virtual void DoSetWrPin(bool high) = 0;
  virtual void DoSetPsPin(bool high) = 0;
  virtual void DoSetRstPin(uint8_t chip, bool high) = 0;
  virtual void DoStrobeDelay() = 0;
  virtual uint32_t DoNowUs() = 0;
  virtual void DoDelayUs(uint16_t us) = 0;
  virtual bool DoUartRead(uint8_t* byte) = 0;
  virtual void DoUartWrite(const uint8_t* data, size_t size) = 0;
};

}  // namespace firmware
}  // namespace tvs
