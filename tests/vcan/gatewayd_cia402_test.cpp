// tvs-gatewayd --backend sim as a CiA 402 drive on real vcan, driven the way an EPOS user
// drives one with cansend (label `vcan`: run through tools/vcan-vm). The simulated LM629
// axis runs in-process in real time.
#include <gtest/gtest.h>
#include <signal.h>

#include <cstdlib>
#include <string>

#include "tests/support/subprocess.h"
#include "tests/support/vcan.h"

namespace tvs {
namespace {

using testsupport::Candump;
using testsupport::Cansend;
using testsupport::Subprocess;
using namespace std::chrono_literals;

constexpr char kIface[] = "vcan0";

class DriveTest : public ::testing::Test {
 protected:
  void SetUp() override {
    gw_ = std::make_unique<Subprocess>(
        testsupport::GatewaydArgv(GW_BIN_DIR, kIface, {"--backend", "sim"}),
        /*merge_stderr=*/true);
    ASSERT_EQ(dump_.NextStartingWith("701#", 10s), "701#00");
  }
  void TearDown() override {
    gw_->Signal(SIGTERM);
    EXPECT_EQ(gw_->Wait(10s), 0);
  }
  std::string Sdo(const std::string& data) {
    EXPECT_EQ(Cansend(kIface, "601#" + data), 0);
    return dump_.NextStartingWith("581#", 5s);
  }
  // 0x6064 position actual, read over SDO.
  int32_t PositionActual() {
    const std::string r = Sdo("4064600000000000");
    EXPECT_EQ(r.substr(0, 12), "581#43646000") << r;
    if (r.size() != 20)
      return INT32_MIN;
    uint32_t v = 0;
    for (int i = 3; i >= 0; --i)
      v = (v << 8) | std::stoul(r.substr(12 + 2 * i, 2), nullptr, 16);
    return static_cast<int32_t>(v);
  }

  Candump dump_{kIface};
  std::unique_ptr<Subprocess> gw_;
};

TEST_F(DriveTest, EposUserSequence_MovesToTargetAndReportsTargetReached) {
  ASSERT_EQ(Cansend(kIface, "000#0101"), 0);
  EXPECT_TRUE(dump_.WaitFor("181#4002", 2s));                  // switch on disabled
  EXPECT_EQ(Sdo("2F60600001000000"), "581#6060600000000000");  // profile position
  EXPECT_EQ(Sdo("2381600064000000"), "581#6081600000000000");  // 100 rpm
  EXPECT_EQ(Sdo("23836000E8030000"), "581#6083600000000000");  // 1000 rpm/s
  EXPECT_EQ(Sdo("237A600000100000"), "581#607A600000000000");  // target 4096
  EXPECT_EQ(Sdo("4061600000000000"), "581#4F61600001000000");  // 0x6061 follows 0x6060
  ASSERT_EQ(Cansend(kIface, "601#2B40600006000000"), 0);
  EXPECT_TRUE(dump_.WaitFor("181#2102", 2s));  // ready to switch on
  ASSERT_EQ(Cansend(kIface, "601#2B4060000F000000"), 0);
  EXPECT_TRUE(dump_.WaitFor("181#3702", 2s));  // operation enabled
  ASSERT_EQ(Cansend(kIface, "601#2B4060001F000000"), 0);
  EXPECT_TRUE(dump_.WaitFor("181#3712", 2s));  // set-point acknowledged (bit 12)
  ASSERT_EQ(Cansend(kIface, "601#2B4060000F000000"), 0);
  // One turn at 100 rpm is 0.6 s plus the ramps; the VM is slow: allow 20 s.
  EXPECT_TRUE(dump_.WaitFor("181#3706", 20s)) << "no target reached (bit 10)";
  EXPECT_NEAR(PositionActual(), 4096, 1);
}

TEST_F(DriveTest, SafetyParameterWhileEnabled_AbortsDeviceState) {
  ASSERT_EQ(Cansend(kIface, "000#0101"), 0);
  EXPECT_EQ(Sdo("2F60600001000000"), "581#6060600000000000");
  ASSERT_EQ(Cansend(kIface, "601#2B40600006000000"), 0);
  ASSERT_EQ(Cansend(kIface, "601#2B4060000F000000"), 0);
  EXPECT_TRUE(dump_.WaitFor("181#3702", 5s));
  // 0x607D:2 max position limit while Operation Enabled: 0x08000022.
  EXPECT_EQ(Sdo("237D600200100000"), "581#807D600222000008");
  ASSERT_EQ(Cansend(kIface, "601#2B40600006000000"), 0);  // back to ready to switch on
  EXPECT_TRUE(dump_.WaitFor("181#2102", 5s));
  EXPECT_EQ(Sdo("237D600200100000"), "581#607D600200000000");
}

}  // namespace
}  // namespace tvs
