#include "firmware/core/fake_hal.h"

#include <cstdio>

namespace tvs::firmware::testing {

std::string FakeHal::Trace(bool with_status) const {
  std::string out;
  for (const std::string& e : events_) {
    if (!with_status && e.size() > 2 && e[2] == 'S') {
      continue;
    }
    if (!out.empty())
      out += ' ';
    out += e;
  }
  return out;
}

std::vector<std::string> FakeHal::Finalize() const {
  std::vector<std::string> out = violations_;
  for (int c = 0; c < 2; ++c) {
    if (!chip[c].read_bytes.empty()) {
      out.push_back("chip " + std::to_string(c) + ": " + std::to_string(chip[c].read_bytes.size()) +
                    " scripted read bytes unused");
    }
  }
  return out;
}

void FakeHal::Event(int c, const char* kind, uint8_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%d:%s %02X", c, kind, v);
  events_.push_back(buf);
}

int FakeHal::SelectedChip(const char* what) {
  const bool low0 = !cs_[0];
  const bool low1 = !cs_[1];
  if (low0 == low1) {
    Violation(std::string(what) + " without exactly one /CS low");
    return -1;
  }
  return low0 ? 0 : 1;
}

void FakeHal::DoSetDataBusOutput(bool output) {
  if (output && !rd_) {
    Violation("D0-D7 driven while /RD low (bus contention)");
  }
  if (!output && !wr_) {
    Violation("D0-D7 released while /WR low");
  }
  data_out_ = output;
}

uint8_t FakeHal::DoReadDataBus() {
  if (rd_ || strobe_chip_ < 0) {
    Violation("D0-D7 sampled outside a read strobe");
    return 0xFF;
  }
  if (!delayed_) {
    Violation("D0-D7 sampled before StrobeDelay() (T10 read access 180 ns)");
  }
  return bus_in_;
}

void FakeHal::DoSetCsPin(uint8_t c, bool high) {
  if (cs_[c] != high && (!rd_ || !wr_)) {
    Violation("/CS changed during a strobe");
  }
  cs_[c] = high;
}

void FakeHal::DoSetPsPin(bool high) {
  if (ps_ != high && (!rd_ || !wr_)) {
    Violation("PS changed during a strobe (T8/T9)");
  }
  ps_ = high;
}

void FakeHal::DoSetRdPin(bool high) {
  if (high == rd_) {
    return;
  }
  rd_ = high;
  if (high) {
    strobe_chip_ = -1;
    return;
  }
  // /RD falling edge: the chip puts a byte on D0-D7.
  now_us += us_per_strobe;
  delayed_ = false;
  if (!wr_) {
    Violation("/RD and /WR low together");
  }
  if (data_out_) {
    Violation("/RD strobe while the MCU drives D0-D7 (bus contention)");
  }
  const int c = SelectedChip("/RD strobe");
  strobe_chip_ = c;
  if (c < 0) {
    return;
  }
  ChipState& st = state_[c];
  if (!ps_) {
    // RDSTAT: always allowed, but never between the two bytes of a word.
    if (st.half_word) {
      Violation("status polled between the two bytes of a word");
    }
    const bool busy = Busy(c);
    bus_in_ = static_cast<uint8_t>(busy ? (chip[c].status | kStatusBusy)
                                        : (chip[c].status & ~kStatusBusy));
    if (busy && st.busy_left > 0) {
      --st.busy_left;
    }
    if (!busy) {
      st.busy_checked = true;
    }
    Event(c, "S", bus_in_);
    return;
  }
  if (!st.half_word) {
    if (!st.busy_checked) {
      Violation("data word read without a not-busy status read first");
    }
    st.half_word = true;
    st.half_word_read = true;
  } else {
    if (!st.half_word_read) {
      Violation("word started as a write, finished as a read");
    }
    st.half_word = false;
    st.busy_checked = false;
    StartBusy(c);
  }
  if (chip[c].read_bytes.empty()) {
    Violation("data read with nothing scripted");
    bus_in_ = 0xEE;
  } else {
    bus_in_ = chip[c].read_bytes.front();
    chip[c].read_bytes.pop_front();
  }
  Event(c, "R", bus_in_);
}

void FakeHal::DoSetWrPin(bool high) {
  if (high == wr_) {
    return;
  }
  wr_ = high;
  if (!high) {
    // /WR falling edge.
    now_us += us_per_strobe;
    delayed_ = false;
    if (!rd_) {
      Violation("/RD and /WR low together");
    }
    strobe_chip_ = SelectedChip("/WR strobe");
    return;
  }
  // /WR rising edge: the chip latches D0-D7.
  const int c = strobe_chip_;
  strobe_chip_ = -1;
  if (!data_out_) {
    Violation("/WR rising while D0-D7 not driven");
  }
  if (!delayed_) {
    Violation("/WR pulse shorter than StrobeDelay() (T14 100 ns)");
  }
  if (c < 0) {
    return;
  }
  ChipState& st = state_[c];
  if (Busy(c)) {
    Violation("write while busy (the chip ignores it)");
  }
  if (!ps_) {
    if (st.half_word) {
      Violation("command written between the two bytes of a word");
    }
    if (!st.busy_checked) {
      Violation("command written without a not-busy status read first");
    }
    st.busy_checked = false;
    StartBusy(c);
    Event(c, "C", bus_out_);
    return;
  }
  if (!st.half_word) {
    if (!st.busy_checked) {
      Violation("data word written without a not-busy status read first");
    }
    st.half_word = true;
    st.half_word_read = false;
  } else {
    if (st.half_word_read) {
      Violation("word started as a read, finished as a write");
    }
    st.half_word = false;
    st.busy_checked = false;
    StartBusy(c);
  }
  Event(c, "W", bus_out_);
}

void FakeHal::DoSetRstPin(uint8_t c, bool high) {
  if (rst_[c] == high) {
    return;
  }
  rst_[c] = high;
  if (!high) {
    state_[c].rst_low_since_us = now_us;
    return;
  }
  char buf[24];
  std::snprintf(buf,
                sizeof buf,
                "%d:RST %uus",
                c,
                static_cast<unsigned>(now_us - state_[c].rst_low_since_us));
  events_.push_back(buf);
  state_[c] = ChipState{};
  chip[c].status = chip[c].status_after_reset;
}

bool FakeHal::DoUartRead(uint8_t* byte) {
  if (uart_rx.empty() || now_us < uart_rx_from_us) {
    return false;
  }
  *byte = uart_rx.front();
  uart_rx.pop_front();
  return true;
}

}  // namespace tvs::firmware::testing
