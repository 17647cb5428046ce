// Every fault of docs/faults.md that the sim backend can produce, injected over CAN and
// recovered by fault reset (issue #6 item 5, label `vcan`: run through tools/vcan-vm). Each
// test asserts the exact EMCY frame of docs/faults.md on 0x081, the 0x603F code, the Fault
// statusword 0x0208 in TPDO1 (181#0802, NMT operational), then the fault reset (controlword
// 0x00, 0x80: rising edge of bit 7) -> 0x0240 (181#4002) and the EMCY clear 081#00...
#include <gtest/gtest.h>
#include <signal.h>

#include <memory>
#include <string>
#include <vector>

#include "tests/support/subprocess.h"
#include "tests/support/vcan.h"
#include "tests/vcan/drive_fixture.h"

namespace tvs::vcantest {
namespace {

using testsupport::Cansend;
using testsupport::RunCommand;
using testsupport::Subprocess;

constexpr char kEmcyClear[] = "081#0000000000000000";
constexpr char kFault[] = "181#0802";             // 0x0208 Fault, NMT operational
constexpr char kSwitchOnDisabled[] = "181#4002";  // 0x0240
constexpr char kCwAnswer[] = "581#6040600000000000";

class FaultsTest : public DriveFixture {
 protected:
  // NMT start and controlword 0x06, 0x0F over SDO: Operation Enabled in profile position.
  void Enable() {
    Write(0x6060, 0, 1, 1);
    StartOperational();
    Controlword(0x06);
    ASSERT_TRUE(dump_->WaitFor("181#2102", 10s));
    Controlword(0x0F);
    ASSERT_TRUE(dump_->WaitFor("181#3702", 10s));
  }
  // 0x603F over SDO (U16 upload: 581#4B3F6000<code LE>0000).
  std::string ErrorCode() { return Sdo("403F600000000000"); }
  // Controlword 0x00 then 0x80; waits for 0x0240 and, unless `clear_seen`, the EMCY clear.
  void FaultReset(bool clear_seen = false) {
    EXPECT_EQ(Sdo(SdoDownload(0x6040, 0, 0x00, 2)), kCwAnswer);
    Controlword(0x80);
    std::vector<std::string> want = {kCwAnswer, kSwitchOnDisabled};
    if (!clear_seen)
      want.push_back(kEmcyClear);
    EXPECT_EQ(WaitForAll(want), "") << "fault reset";
    EXPECT_EQ(ErrorCode(), "581#4B3F600000000000") << "0x603F not cleared";
  }
};

TEST_F(FaultsTest, SoftwarePositionLimit_Emcy8612_ThenFaultReset) {
  StartDaemon();
  Write(0x607D, 2, 8192, 4);  // max position limit 8192 (written before Operation Enabled)
  Enable();
  Write(0x607A, 0, 10000, 4);  // outside the limit: refused before it reaches the chip
  Controlword(0x1F);
  EXPECT_EQ(WaitForAll({kCwAnswer, "081#1286210000000000", kFault}), "");
  EXPECT_EQ(ErrorCode(), "581#4B3F600012860000");
  FaultReset();
  // The axis never moved.
  EXPECT_EQ(ReadI32(0x6064, 0), 0);
}

TEST_F(FaultsTest, ExcessivePositionError_Emcy8611_ThenFaultReset) {
  StartDaemon();
  Write(0x6065, 0, 20, 4);  // following error window 20 counts (LPES)
  Write(0x6081, 0, 12000, 4);
  Write(0x6083, 0, 1000000, 4);  // far beyond what the motor can follow
  Write(0x6084, 0, 1000000, 4);
  Enable();
  Write(0x607A, 0, 40960, 4);
  Controlword(0x1F);
  // Statusword 0x2208: Fault with bit 13 (following error) still set from the last snapshot.
  EXPECT_EQ(WaitForAll({kCwAnswer, "081#1186210000000000", "181#0822"}, 20s), "");
  EXPECT_EQ(ErrorCode(), "581#4B3F600011860000");
  FaultReset();
  // After the reset the drive can be enabled again (chip re-initialised).
  Controlword(0x06);
  EXPECT_TRUE(dump_->WaitFor("181#2102", 10s));
  Controlword(0x0F);
  EXPECT_TRUE(dump_->WaitFor("181#3702", 10s));
}

// The heartbeat timeout also applies 0x1029:1 (default 0: operational -> pre-operational, CiA
// 301 §7.5.2.32), and a pre-operational node sends no PDOs: so the Fault statusword is read
// over SDO (0x0008: bit 9 "remote" is 0 outside operational), and TPDO1 shows it again once
// the master restarts the node.
TEST_F(FaultsTest, MasterHeartbeatLost_Emcy8130_PreOperational_ThenFaultReset) {
  StartDaemon();
  // 0x1016:1 = consumer of node 0x7F's heartbeat, 500 ms. 0x6007 default 1: fault.
  Write(0x1016, 1, (0x7Fu << 16) | 500, 4);
  std::vector<std::string> heartbeat = {
      "cangen", kIface, "-I", "77F", "-L", "1", "-D", "05", "-g", "100"};
  auto master = std::make_unique<Subprocess>(heartbeat);
  ASSERT_TRUE(dump_->WaitFor("77F#05", 10s));
  Enable();
  ASSERT_TRUE(dump_->WaitFor("77F#05", 10s));
  master->Signal(SIGTERM);
  master->Wait(5s);
  master.reset();
  EXPECT_TRUE(dump_->WaitFor("081#3081110000000000", 20s));
  EXPECT_EQ(ErrorCode(), "581#4B3F600030810000");
  EXPECT_EQ(Sdo("4041600000000000"), "581#4B41600008000000");  // Fault, not operational
  // The heartbeat resumes (the Node clears its EMCY), the master restarts the node: TPDO1
  // shows the Fault, and the fault reset recovers.
  master = std::make_unique<Subprocess>(heartbeat);
  EXPECT_EQ(WaitForAll({"77F#05", kEmcyClear}), "");
  ASSERT_EQ(Cansend(kIface, "000#0101"), 0);
  EXPECT_TRUE(dump_->WaitFor(kFault, 10s));
  FaultReset(/*clear_seen=*/true);
}

TEST_F(FaultsTest, CanInterfaceDownAndUp_DaemonKeepsRunningAndAnswersAgain) {
  StartDaemon();
  EXPECT_EQ(Sdo("4000100000000000"), "581#4300100092010200");
  dump_.reset();  // candump exits when its interface goes down
  ASSERT_EQ(RunCommand({"ip", "link", "set", kIface, "down"}), 0);
  bool failed_logged = false;
  while (auto line = gw_->ReadLine(10s)) {
    if (line->find("failed") != std::string::npos) {
      failed_logged = true;
      break;
    }
  }
  EXPECT_TRUE(failed_logged) << "the daemon did not log the interface failure";
  EXPECT_EQ(gw_->Wait(1500ms), std::nullopt) << "the daemon exited while vcan0 was down";
  ASSERT_EQ(RunCommand({"ip", "link", "set", kIface, "up"}), 0);
  bool back_logged = false;
  while (auto line = gw_->ReadLine(10s)) {
    if (line->find("is back") != std::string::npos) {
      back_logged = true;
      break;
    }
  }
  EXPECT_TRUE(back_logged) << "the daemon did not log the interface's return";
  dump_ = std::make_unique<testsupport::Candump>(kIface);
  ASSERT_TRUE(dump_->ready());
  EXPECT_EQ(Sdo("4000100000000000"), "581#4300100092010200");
  EXPECT_EQ(gw_->Wait(0ms), std::nullopt);
}

}  // namespace
}  // namespace tvs::vcantest
