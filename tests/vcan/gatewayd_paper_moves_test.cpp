// The paper's 25 moves over CAN (issue #6 item 5, label `vcan`: run through tools/vcan-vm):
// 5 × 1°, 5°, 15°, 90°, 360° of the simulated TVS axis (tvs-gatewayd --backend sim), with the
// trajectory case of the paper's Table 2 written over SDO: kp 1000, ki 50 and kd 1000, il 2000
// (sim/experiment.h: kd and il are UNCERTAIN there, the simulator's tuned values), profile
// velocity 27 rev/s = 1620 rpm and acceleration 26 rev/s² = 1560 rpm/s. One daemon runs all
// 25 moves in profile position mode, as absolute targets one after the other (each target is
// the previous one + Nr), so every move starts where the last one stopped, as on the real axis.
//
// Nr = round(φr · 4096 / 360), ties away from zero (sim::ReferenceCounts); Nm = the settled
// 0x6064 after the move − the settled 0x6064 before it; error = Nm − Nr, the paper's and
// lm629-sim experiment's definition (each run a move of φr from rest). The offset from the
// absolute target (which carries every earlier move's error forward) is printed beside it.
// Acceptance (LM629 issue): error 0 counts in at least 24 of 25 moves, |error| ≤ 1 in all.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "tests/support/vcan.h"
#include "tests/vcan/drive_fixture.h"

namespace tvs::vcantest {
namespace {

using testsupport::Cansend;

int32_t ReferenceCounts(double deg) {
  return static_cast<int32_t>(std::lround(deg * 4096.0 / 360.0));  // lround: ties away from 0
}

class PaperMovesTest : public DriveFixture {
 protected:
  // Statusword of a 0x181 frame ("181#3706" -> 0x0637), or -1 if `f` is not one.
  static int Statusword(const std::string& f) {
    if (f.rfind("181#", 0) != 0 || f.size() != 8)
      return -1;
    return static_cast<int>(ParseLe(f, 4, 2));
  }
  // Waits for a TPDO1 statusword with (sw & mask) == value; the statuswords seen are
  // appended to `seen` (for the failure message).
  bool WaitStatus(uint16_t mask,
                  uint16_t value,
                  std::chrono::milliseconds timeout,
                  std::string& seen) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      const std::string f = dump_->NextStartingWith("181#", 1s);
      const int sw = Statusword(f);
      if (sw < 0)
        continue;
      seen += f + " ";
      if ((sw & mask) == value)
        return true;
    }
    return false;
  }
};

TEST_F(PaperMovesTest, TwentyFiveMoves_FinalErrorZeroIn24_AtMostOneInAll) {
  StartDaemon();
  Write(0x60FB, 1, 1000, 2);  // kp
  Write(0x60FB, 2, 50, 2);    // ki
  Write(0x60FB, 3, 1000, 2);  // kd
  Write(0x2610, 0, 2000, 2);  // integration limit
  Write(0x6060, 0, 1, 1);     // profile position
  Write(0x6081, 0, 1620, 4);  // 27 rev/s
  Write(0x6083, 0, 1560, 4);  // 26 rev/s²
  Write(0x6084, 0, 1560, 4);
  StartOperational();
  ASSERT_EQ(Cansend(kIface, "301#060000000000"), 0);
  ASSERT_TRUE(dump_->WaitFor("181#2102", 10s));
  ASSERT_EQ(Cansend(kIface, "301#0F0000000000"), 0);
  ASSERT_TRUE(dump_->WaitFor("181#3702", 10s));

  struct Row {
    double deg;
    int32_t nr, nm, error, offset;
  };
  std::vector<Row> rows;
  int32_t target = 0;
  int32_t before = SettledPosition();
  ASSERT_EQ(before, 0);
  for (double deg : {1.0, 5.0, 15.0, 90.0, 360.0}) {
    for (int run = 1; run <= 5; ++run) {
      const int32_t nr = ReferenceCounts(deg);
      target += nr;
      const std::string t = LeHex(static_cast<uint32_t>(target), 4);
      std::string seen;
      // RPDO2: new set-point (bit 4) with the absolute target, then release bit 4.
      ASSERT_EQ(Cansend(kIface, "301#1F00" + t), 0);
      ASSERT_TRUE(WaitStatus(1u << 12, 1u << 12, 5s, seen))
          << deg << "° run " << run << ": " << seen;
      ASSERT_EQ(Cansend(kIface, "301#0F00" + t), 0);
      ASSERT_TRUE(WaitStatus((1u << 12) | (1u << 10), 1u << 10, 20s, seen))
          << deg << "° run " << run << ": no target reached; " << seen;
      const int32_t after = SettledPosition();
      ASSERT_NE(after, INT32_MIN) << "position did not settle";
      rows.push_back({deg, nr, after - before, after - before - nr, after - target});
      before = after;
    }
  }

  std::printf("%8s %4s %6s %6s %6s %7s\n", "target", "run", "Nr", "Nm", "error", "offset");
  int exact = 0, within_one = 0;
  for (size_t i = 0; i < rows.size(); ++i) {
    const Row& r = rows[i];
    std::printf("%7.0f° %4zu %6d %6d %6d %7d\n", r.deg, i % 5 + 1, r.nr, r.nm, r.error, r.offset);
    exact += r.error == 0;
    within_one += std::abs(r.error) <= 1;
  }
  std::printf("error 0 in %d/25 moves, |error| <= 1 in %d/25\n", exact, within_one);
  EXPECT_EQ(rows.size(), 25u);
  EXPECT_GE(exact, 24);
  EXPECT_EQ(within_one, 25);
}

}  // namespace
}  // namespace tvs::vcantest
