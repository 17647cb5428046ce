// tvsctl against a live tvs-gatewayd on vcan0 (label vcan; run where vcan0 exists:
// `tools/vcan-vm -- build/bin/tvsctl_vcan_test`). Both programs come from this build's bin
// directory (GW_BIN_DIR). The node runs without a backend: its CiA 301 side (SDO, NMT,
// heartbeat, PDO configuration) is what these tests exercise; the CiA 402 commands are
// unit-tested against a scripted drive (cia402_master_test.cpp) until the drive objects land.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "tests/support/subprocess.h"
#include "tests/support/vcan.h"

namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using ::testing::HasSubstr;
using tvs::testsupport::Candump;
using tvs::testsupport::RunCommand;
using tvs::testsupport::Subprocess;

const std::string kBin = GW_BIN_DIR;

struct CmdRun {
  int status = -1;
  std::string output;  // stdout and stderr
};

CmdRun Tvsctl(std::vector<std::string> args) {
  std::vector<std::string> argv = {kBin + "/tvsctl", "--can", "vcan0"};
  argv.insert(argv.end(), args.begin(), args.end());
  CmdRun r;
  // Generous: inside the TCG VM everything runs 10-15 times slower.
  r.status = RunCommand(argv, seconds(60), &r.output);
  return r;
}

/// One gateway (node 5, heartbeat 100 ms) for the whole suite: started once, stopped at the
/// end. Ready once an SDO read answers.
class TvsctlVcan : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    gateway_ = new Subprocess(
        {kBin + "/tvs-gatewayd", "--can", "vcan0", "--node-id", "5", "--heartbeat-ms", "100"},
        /*merge_stderr=*/true);
    for (int i = 0; i < 50; ++i) {
      if (Tvsctl({"--timeout-ms", "200", "sdo", "read", "5", "1000:0"}).status == 0) {
        ready_ = true;
        break;
      }
    }
  }
  static void TearDownTestSuite() {
    delete gateway_;
    gateway_ = nullptr;
  }
  void SetUp() override { ASSERT_TRUE(ready_) << "tvs-gatewayd on vcan0 never answered"; }

  static Subprocess* gateway_;
  static bool ready_;
};

Subprocess* TvsctlVcan::gateway_ = nullptr;
bool TvsctlVcan::ready_ = false;

TEST_F(TvsctlVcan, Scan_FindsNode5WithDeviceType) {
  const CmdRun r = Tvsctl({"scan"});
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output,
              HasSubstr("node 5: device type 0x00020192, vendor 0x00000000, product "
                        "0x00000629"));
}

TEST_F(TvsctlVcan, SdoRead_DeviceName_PrintsString) {
  const CmdRun r = Tvsctl({"sdo", "read", "5", "0x1008:0"});
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output, "TVS LM629 CANopen gateway\n");
}

TEST_F(TvsctlVcan, SdoRead_Block_PrintsString) {
  const CmdRun r = Tvsctl({"sdo", "read", "5", "0x1008:0", "--block"});
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output, "TVS LM629 CANopen gateway\n");
}

TEST_F(TvsctlVcan, SdoRead_MissingObject_PrintsAbortAndExits4) {
  const CmdRun r = Tvsctl({"sdo", "read", "5", "0x9999:0"});
  EXPECT_EQ(r.status, 4);
  EXPECT_EQ(r.output,
            "tvsctl: node 5: SDO abort 0x06020000: Object does not exist in the object "
            "dictionary\n");
}

TEST_F(TvsctlVcan, SdoRead_AbsentNode_PrintsTimeoutAndExits3) {
  const CmdRun r = Tvsctl({"sdo", "read", "9", "0x1000:0"});
  EXPECT_EQ(r.status, 3);
  EXPECT_EQ(r.output, "tvsctl: node 9: no answer to SDO upload 0x1000:00 within 1000 ms\n");
}

TEST_F(TvsctlVcan, SdoWriteThenRead_ByName_RoundTrips) {
  EXPECT_EQ(Tvsctl({"sdo", "write", "5", "Producer heartbeat time", "250"}).status, 0);
  const CmdRun r = Tvsctl({"sdo", "read", "5", "Producer heartbeat time"});
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output, "250 (0x00FA)\n");
  EXPECT_EQ(Tvsctl({"sdo", "write", "5", "1017:0", "100", "--type", "u16"}).status, 0);
}

TEST_F(TvsctlVcan, NmtStart_HeartbeatShowsOperational) {
  Candump dump("vcan0", "705:7FF");
  ASSERT_TRUE(dump.ready());
  const CmdRun r = Tvsctl({"nmt", "start", "5"});
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output, "NMT start -> node 5 (000#0105)\n");
  bool operational = false;
  for (int i = 0; i < 50 && !operational; ++i) {
    operational = dump.NextFrame(seconds(5)) == "705#05";
  }
  EXPECT_TRUE(operational);
  EXPECT_EQ(Tvsctl({"nmt", "preop", "5"}).status, 0);
}

TEST_F(TvsctlVcan, PdoMapThenShow_RoundTrips) {
  // Until the CiA 402 objects land, the error register (0x1001) is the node's only
  // TPDO-mappable object.
  const CmdRun map = Tvsctl({"pdo", "map", "5", "tpdo", "2", "0x1001:0", "Error register"});
  EXPECT_EQ(map.status, 0) << map.output;
  EXPECT_EQ(map.output, "node 5: TPDO2 mapped: 0x1001:00 8 bit 0x1001:00 8 bit\n");
  const CmdRun show = Tvsctl({"pdo", "show", "5"});
  EXPECT_EQ(show.status, 0) << show.output;
  EXPECT_THAT(show.output,
              HasSubstr("TPDO2 cob-id 0x285 (valid) transmission 255 entries 2\n"
                        "  0x1001:00 8 bit  Error register\n"
                        "  0x1001:00 8 bit  Error register\n"));
}

TEST_F(TvsctlVcan, MonitorTpdo_DecodesPeriodicTpdo) {
  // TPDO3 = error register, event-driven with a 50 ms event timer, sent in operational.
  ASSERT_EQ(Tvsctl({"pdo", "map", "5", "tpdo", "3", "0x1001:0", "--transmission", "254"}).status,
            0);
  ASSERT_EQ(Tvsctl({"sdo", "write", "5", "0x1802:5", "50", "--type", "u16"}).status, 0);
  ASSERT_EQ(Tvsctl({"nmt", "start", "5"}).status, 0);
  const CmdRun r = Tvsctl({"--json", "monitor", "5", "--tpdo", "--count", "2"});
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output,
              ::testing::MatchesRegex("(\\{\"time_ms\":[0-9]+,\"node\":5,\"statusword\":\"-\","
                                      "\"state\":\"-\",\"mode\":0,\"target\":\"-\","
                                      "\"position\":\"-\",\"following_error\":\"-\"\\}\n){2}"));
  EXPECT_EQ(Tvsctl({"nmt", "preop", "5"}).status, 0);
}

}  // namespace
