// Shared fixture of the end-to-end CiA 402 tests on vcan (label `vcan`, run through
// tools/vcan-vm): tvs-gatewayd as node 1 on vcan0, a candump of the whole bus, and the SDO
// expedited transfers a master types with cansend. Expectations stay exact frames; the
// helpers only spare each test the little-endian hex arithmetic.
#pragma once

#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/can_text.h"
#include "tests/support/subprocess.h"
#include "tests/support/vcan.h"

namespace tvs::vcantest {

using namespace std::chrono_literals;

inline constexpr char kIface[] = "vcan0";

using testsupport::LeHex;
using testsupport::ParseLe;

/// "2B4060000F000000" style SDO request data (without "601#") for an expedited download of
/// `bytes` (1, 2, 4) to index:sub.
inline std::string SdoDownload(uint16_t index, uint8_t sub, uint32_t value, int bytes) {
  const char* cmd = bytes == 1 ? "2F" : bytes == 2 ? "2B" : "23";
  return cmd + LeHex(index, 2) + LeHex(sub, 1) + LeHex(value, 4);
}

/// The server's answer to SdoDownload(): "581#60<index><sub>00000000".
inline std::string SdoDownloadOk(uint16_t index, uint8_t sub) {
  return "581#60" + LeHex(index, 2) + LeHex(sub, 1) + "00000000";
}

class DriveFixture : public ::testing::Test {
 protected:
  /// Starts the daemon (node 1, no heartbeat) with `extra` arguments (default: --backend sim)
  /// and waits for its boot-up frame.
  void StartDaemon(std::vector<std::string> extra = {"--backend", "sim"}) {
    gw_ = std::make_unique<testsupport::Subprocess>(
        testsupport::GatewaydArgv(GW_BIN_DIR, kIface, extra), /*merge_stderr=*/true);
    ASSERT_EQ(dump_->NextStartingWith("701#", 20s), "701#00") << "no boot-up message";
  }
  void TearDown() override {
    DrainLog(300ms);
    if (HasFailure())
      std::fprintf(stderr, "tvs-gatewayd said:\n%s", log_.c_str());
    if (gw_) {
      gw_->Signal(SIGTERM);
      EXPECT_EQ(gw_->Wait(20s), 0) << "daemon did not exit cleanly on SIGTERM";
      // The exit counters (frames in/out, kernel drops) say where frames went on a failure.
      if (HasFailure()) {
        while (auto line = gw_->ReadLine(100ms))
          std::fprintf(stderr, "%s\n", line->c_str());
      }
    }
  }
  /// Sends "601#<data>" and returns the next 0x581 frame ("" after 5 s).
  std::string Sdo(const std::string& data) {
    EXPECT_EQ(testsupport::Cansend(kIface, "601#" + data), 0);
    return dump_->NextStartingWith("581#", 10s);
  }
  /// Expedited download that must succeed (the exact 0x581 answer is asserted).
  void Write(uint16_t index, uint8_t sub, uint32_t value, int bytes) {
    EXPECT_EQ(Sdo(SdoDownload(index, sub, value, bytes)), SdoDownloadOk(index, sub))
        << std::hex << "write 0x" << index << ":" << int{sub} << " = " << std::dec << value;
  }
  /// Expedited upload of a 4-byte object (the answer "581#43<idx><sub><value>" is asserted).
  int32_t ReadI32(uint16_t index, uint8_t sub) {
    const std::string r = Sdo("40" + LeHex(index, 2) + LeHex(sub, 1) + "00000000");
    const std::string head = "581#43" + LeHex(index, 2) + LeHex(sub, 1);
    EXPECT_EQ(r.substr(0, head.size()), head) << r;
    if (r.size() != 20 || r.substr(0, head.size()) != head)
      return INT32_MIN;
    return static_cast<int32_t>(ParseLe(r, 12, 4));
  }
  /// Controlword over SDO (the EPOS user's way).
  void Controlword(uint16_t cw) {
    ASSERT_EQ(testsupport::Cansend(kIface, "601#" + SdoDownload(0x6040, 0, cw, 2)), 0);
  }
  /// 0x6064 once it has not changed for `stable` (read every 50 ms; INT32_MIN after
  /// `timeout`): the experiment's "encoder count unchanged for the settle window".
  int32_t SettledPosition(std::chrono::milliseconds stable = 150ms,
                          std::chrono::milliseconds timeout = 10s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    int32_t last = ReadI32(0x6064, 0);
    auto since = std::chrono::steady_clock::now();
    while (std::chrono::steady_clock::now() < deadline) {
      RunSleep(50ms);
      const int32_t now = ReadI32(0x6064, 0);
      if (now != last) {
        last = now;
        since = std::chrono::steady_clock::now();
      } else if (std::chrono::steady_clock::now() - since >= stable) {
        return now;
      }
    }
    return INT32_MIN;
  }
  /// Reads bus frames until every frame in `frames` has appeared (any order, others
  /// skipped). Returns "" on success, else what was missing and every frame seen.
  std::string WaitForAll(std::vector<std::string> frames, std::chrono::milliseconds timeout = 10s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    std::string seen;
    while (!frames.empty() && std::chrono::steady_clock::now() < deadline) {
      const std::string f = dump_->NextFrame(500ms);
      if (f.empty())
        continue;
      if (seen.size() < 2000)
        seen += f + " ";
      std::erase(frames, f);
    }
    if (frames.empty())
      return "";
    std::string missing = "missing:";
    for (const auto& f : frames)
      missing += " " + f;
    return missing + "; seen: " + seen;
  }
  /// Reads what the daemon logged so far (its stdout+stderr pipe must not fill up, or the
  /// daemon would block in a log write) into log_, until `quiet` passes without a line.
  void DrainLog(std::chrono::milliseconds quiet = 0ms) {
    if (!gw_)
      return;
    while (auto line = gw_->ReadLine(quiet)) {
      if (log_.size() < 20000)
        log_ += *line + "\n";
      else
        ++log_lines_dropped_;
    }
  }
  /// NMT start; waits for TPDO1 with 0x0240 (switch on disabled, NMT operational).
  void StartOperational() {
    ASSERT_EQ(testsupport::Cansend(kIface, "000#0101"), 0);
    ASSERT_EQ(WaitForAll({"181#4002"}, 20s), "") << "no switch on disabled after NMT start";
  }
  /// SIGTERM, a clean exit (asserted), and the rest of the daemon's output read into log_;
  /// returns its "stopped: frames_in=… kernel_dropped=…" line (the exit counters), "" if it
  /// printed none. The daemon is gone afterwards (TearDown has nothing left to stop).
  std::string StopDaemon() {
    std::string stopped;
    if (!gw_)
      return stopped;
    gw_->Signal(SIGTERM);
    EXPECT_EQ(gw_->Wait(20s), 0) << "daemon did not exit cleanly on SIGTERM";
    int shutdown_lines = 0;
    while (auto line = gw_->ReadLine(100ms)) {
      if (line->find("stopped: ") != std::string::npos)
        stopped = *line;
      if (line->find("shutdown complete") != std::string::npos)
        ++shutdown_lines;
      if (log_.size() < 20000)
        log_ += *line + "\n";
      else
        ++log_lines_dropped_;
    }
    // Once, however many frames were still queued (it was logged per frame once).
    EXPECT_LE(shutdown_lines, 1) << "the shutdown line repeats";
    gw_.reset();
    return stopped;
  }
  /// The number after " name=" in a "stopped: a=1 b=2" line; -1 if it is not there.
  static long long ExitCounter(const std::string& line, const std::string& name) {
    const std::string key = " " + name + "=";
    const size_t at = line.find(key);
    if (at == std::string::npos)
      return -1;
    return std::strtoll(line.c_str() + at + key.size(), nullptr, 10);
  }
  /// Polling interval only (never used as a wait for an event: those wait on frames).
  static void RunSleep(std::chrono::milliseconds d) { std::this_thread::sleep_for(d); }

  std::unique_ptr<testsupport::Candump> dump_ = std::make_unique<testsupport::Candump>(kIface);
  std::unique_ptr<testsupport::Subprocess> gw_;
  std::string log_;
  int log_lines_dropped_ = 0;
};

}  // namespace tvs::vcantest
