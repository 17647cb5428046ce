// tvs-gatewayd --backend sim driven by PDOs only, with SYNC at 1 kHz (issue #6 item 5, label
// `vcan`: run through tools/vcan-vm). TPDO2 (0x6041 + 0x6064, docs/cia402.md "Default PDO
// mapping") is switched to transmission type 1 (every SYNC); RPDO2 (controlword + target)
// carries the whole profile-position handshake.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "tests/support/subprocess.h"
#include "tests/support/vcan.h"
#include "tests/vcan/drive_fixture.h"

namespace tvs::vcantest {
namespace {

using testsupport::Cansend;
using testsupport::Subprocess;

class PdoSyncTest : public DriveFixture {};

TEST_F(PdoSyncTest, Rpdo2MovesAxis_Tpdo2FollowsEverySync) {
  StartDaemon();
  // TPDO2 transmission type 1: synchronous, every SYNC (0x1801:2, allowed while valid).
  EXPECT_EQ(Sdo("2F01180201000000"), "581#6001180200000000");
  EXPECT_EQ(Sdo("4001180200000000"), "581#4F01180201000000");
  Write(0x6060, 0, 1, 1);    // profile position
  Write(0x6081, 0, 300, 4);  // 300 rpm: one turn takes ~0.25 s, ~250 SYNCs of motion
  Write(0x6083, 0, 3000, 4);
  StartOperational();

  // 1 kHz SYNC producer (cangen -g 1: one frame per ms; the VM may reach less, measured below).
  Subprocess sync({"cangen", kIface, "-I", "080", "-L", "0", "-g", "1"});

  int frames = 0, syncs = 0, tpdo2 = 0, sync_then_tpdo2 = 0;
  bool last_was_sync = false, saw_ack = false, saw_reached = false, saw_reached_before_ack = false;
  double first_sync_s = 0, last_sync_s = 0;
  int32_t last_position = INT32_MIN;
  std::string last_tpdo2;
  // Reads bus frames until `want` appears on 0x281's statusword (or `frame` exactly), counting.
  auto pump = [&](const std::string& until, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      double ts = 0;
      const std::string f = dump_->NextFrame(&ts, 1s);
      if (++frames % 256 == 0)
        DrainLog();
      if (f.empty())
        continue;
      if (f == "080#") {
        ++syncs;
        if (first_sync_s == 0)
          first_sync_s = ts;
        last_sync_s = ts;
        last_was_sync = true;
      } else if (f.rfind("281#", 0) == 0) {
        ++tpdo2;
        if (last_was_sync)
          ++sync_then_tpdo2;
        last_was_sync = false;
        EXPECT_EQ(f.size(), 4u + 12u) << f;  // 6 bytes: statusword + position
        if (f.size() == 16) {
          last_tpdo2 = f;
          const uint32_t sw = ParseLe(f, 4, 2);
          last_position = static_cast<int32_t>(ParseLe(f, 8, 4));
          if (sw & (1u << 12))
            saw_ack = true;
          if ((sw & (1u << 10)) && saw_ack && last_position >= 4095)
            saw_reached = true;
          if ((sw & (1u << 10)) && !saw_ack && last_position >= 4095)
            saw_reached_before_ack = true;
        }
      }
      if (f == until)
        return true;
    }
    return false;
  };

  // Wait for the SYNC stream to be there before counting the move.
  ASSERT_TRUE(pump("080#", 10s)) << "no SYNC from cangen";
  // RPDO2 = controlword (16) + target position (32).
  ASSERT_EQ(Cansend(kIface, "301#060000000000"), 0);
  EXPECT_TRUE(pump("181#2102", 10s)) << "0x06 did not give ready to switch on";
  ASSERT_EQ(Cansend(kIface, "301#0F0000000000"), 0);
  EXPECT_TRUE(pump("181#3702", 10s)) << "0x0F did not give operation enabled";
  ASSERT_EQ(Cansend(kIface, "301#1F0000100000"), 0);  // new set-point, target 4096
  EXPECT_TRUE(pump("181#3712", 10s)) << "no set-point acknowledge (bit 12)";
  ASSERT_EQ(Cansend(kIface, "301#0F0000100000"), 0);
  EXPECT_TRUE(pump("181#3706", 20s)) << "no target reached (bit 10)";
  // Keep counting a little after arrival so the TPDO carries the settled position.
  const int syncs_at_arrival = syncs;
  while (syncs < syncs_at_arrival + 200 && pump("080#", 10s)) {
  }
  sync.Signal(SIGTERM);
  sync.Wait(5s);
  // Drain what is still in candump's pipe (TPDOs of the last SYNCs).
  pump("never", 300ms);

  const double span_s = last_sync_s - first_sync_s;
  const double ratio = syncs ? static_cast<double>(tpdo2) / syncs : 0.0;
  DrainLog(300ms);
  std::printf("daemon log (%d lines not kept):\n%s", log_lines_dropped_, log_.c_str());
  std::printf(
      "SYNC frames %d over %.3f s (%.0f Hz), TPDO2 frames %d, ratio TPDO2/SYNC %.4f, "
      "SYNC immediately followed by TPDO2 %d; last TPDO2 %s\n",
      syncs,
      span_s,
      span_s > 0 ? (syncs - 1) / span_s : 0.0,
      tpdo2,
      ratio,
      sync_then_tpdo2,
      last_tpdo2.c_str());
  EXPECT_GE(syncs, 300);
  // Every SYNC in operational produces exactly one TPDO2: equal counts (the last SYNC's TPDO
  // may be cut off by the drain).
  EXPECT_LE(std::abs(tpdo2 - syncs), 1) << "ratio " << ratio;
  EXPECT_TRUE(saw_ack) << "no TPDO2 with bit 12";
  EXPECT_TRUE(saw_reached) << "no TPDO2 with bit 10 after bit 12 at 4096";
  EXPECT_FALSE(saw_reached_before_ack);
  EXPECT_NEAR(last_position, 4096, 1) << last_tpdo2;
}

}  // namespace
}  // namespace tvs::vcantest
