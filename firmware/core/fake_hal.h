// Test double for Hal (host only, C++20): a pin-level model of the LM629 host port, simple
// enough to check bus-cycle ordering, plus a fake microsecond clock and UART.
//
// Each chip decodes strobes the way the datasheet describes (LM629 datasheet bus cycles and busy
// bit): /WR rising with /CS low latches D0-D7 (PS low: command, PS high: data byte); /RD falling
// with /CS low drives the status byte (PS low) or the next scripted data byte (PS high). Busy is
// set after a command and after the second byte of each word, for `busy_polls` status reads.
//
// Every transfer is logged as an event "<chip>:<kind> <hex>": S = status read, C = command
// write, W = data byte write, R = data byte read, plus "<chip>:RST <n>us" for a reset pulse.
// Anything the datasheet forbids is logged in violations(): a command or word started without
// a not-busy status read first, a status poll between the two bytes of a word, a write while
// busy, a strobe without exactly one /CS low, /RD and /WR low together, D0-D7 driven by the
// MCU during /RD or not driven during /WR, PS or /CS changing during a strobe, a strobe shorter
// than StrobeDelay(), and a data read with nothing scripted.
#pragma once

#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "firmware/core/hal.h"
#include "firmware/core/lm629_bus.h"

namespace tvs::firmware::testing {

struct FakeChip {
  uint8_t status = 0x80;    ///< status byte when not busy (busy bit is added by the model)
  int busy_polls = 1;       ///< status reads that report busy after a command/word
  bool stuck_busy = false;  ///< busy forever (a dead or held chip)
  uint8_t status_after_reset = 0x00;  ///< status once /RST has pulsed (datasheet: 00h)
  std::deque<uint8_t> read_bytes;     ///< data bytes the chip returns, in order
};

class FakeHal final : public Hal {
 public:
  FakeChip chip[2];
  uint32_t now_us = 0;
  uint32_t us_per_strobe = 1;  ///< fake time each bus strobe takes
  std::deque<uint8_t> uart_rx;
  uint32_t uart_rx_from_us = 0;  ///< uart_rx is readable only once now_us reaches this
  std::vector<uint8_t> uart_tx;

  const std::vector<std::string>& events() const { return events_; }
  const std::vector<std::string>& violations() const { return violations_; }
  /// Events joined with spaces; optionally without status reads (busy polls).
  std::string Trace(bool with_status = true) const;
  void ClearEvents() { events_.clear(); }
  /// What a test expects to be empty at its end (pigweed-mock style): every violation, plus one
  /// entry per chip that still has scripted read bytes nobody read.
  std::vector<std::string> Finalize() const;
  void Feed(const std::vector<uint8_t>& bytes) {
    uart_rx.insert(uart_rx.end(), bytes.begin(), bytes.end());
  }

 private:
  struct ChipState {
    int busy_left = 0;
    bool busy_checked = false;  // a not-busy status was read since the last command/word
    bool half_word = false;     // first byte of a data word transferred
    bool half_word_read = false;
    uint32_t rst_low_since_us = 0;
  };

  void DoSetDataBusOutput(bool output) override;
  void DoWriteDataBus(uint8_t value) override { bus_out_ = value; }
  uint8_t DoReadDataBus() override;
  void DoSetCsPin(uint8_t c, bool high) override;
  void DoSetRdPin(bool high) override;
  void DoSetWrPin(bool high) override;
  void DoSetPsPin(bool high) override;
  void DoSetRstPin(uint8_t c, bool high) override;
  void DoStrobeDelay() override { delayed_ = true; }
  uint32_t DoNowUs() override { return now_us; }
  void DoDelayUs(uint16_t us) override { now_us += us; }
  bool DoUartRead(uint8_t* byte) override;
  void DoUartWrite(const uint8_t* data, size_t size) override {
    uart_tx.insert(uart_tx.end(), data, data + size);
  }

  int SelectedChip(const char* what);
  void Violation(const std::string& what) { violations_.push_back(what); }
  void Event(int c, const char* kind, uint8_t v);
  bool Busy(int c) const { return chip[c].stuck_busy || state_[c].busy_left > 0; }
  void StartBusy(int c) { state_[c].busy_left = chip[c].busy_polls; }

  ChipState state_[2];
  bool data_out_ = false;
  uint8_t bus_out_ = 0;
  uint8_t bus_in_ = 0xFF;
  bool cs_[2] = {true, true};
  bool rd_ = true;
  bool wr_ = true;
  bool ps_ = true;
  bool rst_[2] = {true, true};
  bool delayed_ = false;
  int strobe_chip_ = -1;
  std::vector<std::string> events_;
  std::vector<std::string> violations_;
};

}  // namespace tvs::firmware::testing
