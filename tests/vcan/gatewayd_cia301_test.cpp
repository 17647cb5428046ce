// tvs-gatewayd as a CiA 301 node on real vcan, driven only with can-utils (label `vcan`:
// run through tools/vcan-vm). Every expectation is the exact frame a master would see.
#include <gtest/gtest.h>
#include <signal.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

#include "tests/support/subprocess.h"
#include "tests/support/vcan.h"

namespace tvs {
namespace {

using testsupport::Candump;
using testsupport::Cansend;
using testsupport::RunCommand;
using testsupport::Subprocess;
using namespace std::chrono_literals;

constexpr char kIface[] = "vcan0";

class GatewaydTest : public ::testing::Test {
 protected:
  // Starts the daemon as node 5 and waits for its boot-up message.
  void StartDaemon(std::vector<std::string> extra = {}) {
    std::vector<std::string> argv = {
        std::string(GW_BIN_DIR) + "/tvs-gatewayd", "--can", kIface, "--node-id", "5"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    gw_ = std::make_unique<Subprocess>(argv, /*merge_stderr=*/true);
    // Exactly the boot-up: a heartbeat the previous daemon of this test sent before it was
    // stopped (0x1017 may have been stored) can still be queued in candump's output.
    ASSERT_TRUE(dump_.WaitFor("705#00", 10s)) << "no boot-up message";
  }
  void TearDown() override {
    if (gw_) {
      gw_->Signal(SIGTERM);
      EXPECT_EQ(gw_->Wait(10s), 0) << "daemon did not exit cleanly on SIGTERM";
    }
  }
  // Sends an SDO request to node 5 and returns the node's answer (0x585 frame).
  std::string Sdo(const std::string& request_data) {
    EXPECT_EQ(Cansend(kIface, "605#" + request_data), 0);
    return dump_.NextStartingWith("585#", 5s);
  }

  Candump dump_{kIface};
  std::unique_ptr<Subprocess> gw_;
};

TEST_F(GatewaydTest, BootUp_ThenDeviceTypeAndIdentity) {
  StartDaemon({"--heartbeat-ms", "0"});
  EXPECT_EQ(Sdo("4000100000000000"), "585#4300100092010200");  // 0x1000 = 0x00020192
  EXPECT_EQ(Sdo("4018100000000000"), "585#4F18100004000000");  // 0x1018:0 = 4
  EXPECT_EQ(Sdo("4018100100000000"), "585#4318100100000000");  // vendor id (not maxon's)
  EXPECT_EQ(Sdo("4018100200000000"), "585#4318100229060000");  // product code 0x629
  EXPECT_EQ(Sdo("4018100300000000"), "585#4318100300000100");  // revision 1.0
}

TEST_F(GatewaydTest, SegmentedUpload_OfDeviceName) {
  StartDaemon({"--heartbeat-ms", "0"});
  // Initiate: segmented, size indicated.
  const std::string init = Sdo("4008100000000000");
  ASSERT_EQ(init.substr(0, 12), "585#41081000");
  const int size = std::stoi(init.substr(12, 2), nullptr, 16);
  std::string name;
  bool toggle = false;
  for (;;) {
    const std::string seg = Sdo(toggle ? "7000000000000000" : "6000000000000000");
    ASSERT_EQ(seg.size(), 20u) << seg;
    const int cmd = std::stoi(seg.substr(4, 2), nullptr, 16);
    EXPECT_EQ((cmd >> 4) & 1, toggle ? 1 : 0) << "toggle bit in " << seg;
    const int unused = (cmd >> 1) & 7;
    for (int i = 0; i < 7 - unused; ++i) {
      name.push_back(static_cast<char>(std::stoi(seg.substr(6 + 2 * i, 2), nullptr, 16)));
    }
    toggle = !toggle;
    if (cmd & 1)
      break;
  }
  EXPECT_EQ(static_cast<int>(name.size()), size);
  EXPECT_EQ(name.rfind("TVS LM629", 0), 0u) << name;
}

TEST_F(GatewaydTest, Aborts_NoObjectAndWrongSize) {
  StartDaemon({"--heartbeat-ms", "0"});
  EXPECT_EQ(Sdo("4099990000000000"), "585#8099990000000206");  // 0x06020000
  EXPECT_EQ(Sdo("4018100900000000"), "585#8018100911000906");  // 0x06090011 no sub-index
  EXPECT_EQ(Sdo("2317100064000000"), "585#8017100010000706");  // 4 bytes to U16: 0x06070010
  EXPECT_EQ(Sdo("2300100000000000"), "585#8000100002000106");  // 0x1000 read-only
  EXPECT_EQ(Sdo("2B17100064000000"), "585#6017100000000000");  // right size: accepted
}

TEST_F(GatewaydTest, Heartbeat_AtConfiguredPeriod) {
  StartDaemon({"--heartbeat-ms", "100"});
  std::vector<double> t;
  for (int i = 0; i < 11; ++i) {
    double ts = 0;
    ASSERT_EQ(dump_.NextStartingWith("705#", 2s, &ts), "705#7F");  // pre-operational
    t.push_back(ts);
  }
  const double mean_ms = (t.back() - t.front()) / 10 * 1000;
  // The VM runs 10-15x slower than the host; the daemon's timer still runs on wall time.
  EXPECT_NEAR(mean_ms, 100.0, 15.0);
}

TEST_F(GatewaydTest, Nmt_StartStopPreopAndReset) {
  StartDaemon({"--heartbeat-ms", "0"});
  ASSERT_EQ(Cansend(kIface, "000#0105"), 0);  // start node 5
  // Heartbeat off: ask the state through 0x1017 = 50 ms for a moment.
  EXPECT_EQ(Sdo("2B17100032000000"), "585#6017100000000000");
  EXPECT_TRUE(dump_.WaitFor("705#05", 2s));
  ASSERT_EQ(Cansend(kIface, "000#0205"), 0);  // stop
  EXPECT_TRUE(dump_.WaitFor("705#04", 2s));
  // Stopped: SDO is not served.
  ASSERT_EQ(Cansend(kIface, "605#4000100000000000"), 0);
  EXPECT_EQ(dump_.NextStartingWith("585#", 500ms), "");
  ASSERT_EQ(Cansend(kIface, "000#8005"), 0);  // enter pre-operational
  EXPECT_TRUE(dump_.WaitFor("705#7F", 2s));
  ASSERT_EQ(Cansend(kIface, "000#8100"), 0);  // reset node (broadcast)
  EXPECT_TRUE(dump_.WaitFor("705#00", 2s));   // boot-up again
  // Reset node restored 0x1017 to its default (0 here): no heartbeat follows.
  EXPECT_EQ(Sdo("4017100000000000"), "585#4B17100000000000");
}

TEST_F(GatewaydTest, TpdoRemappedOverSdo_CarriesTheMappedObject) {
  StartDaemon({"--heartbeat-ms", "0"});
  // The standard procedure: invalidate, clear, map, count, type, timer, validate.
  EXPECT_EQ(Sdo("2300180185010080"), "585#6000180100000000");  // 0x1800:1 = 0x80000185
  EXPECT_EQ(Sdo("2F001A0000000000"), "585#60001A0000000000");  // 0x1A00:0 = 0
  EXPECT_EQ(Sdo("23001A0108000110"), "585#60001A0100000000");  // 0x1A00:1 = 0x10010008
  EXPECT_EQ(Sdo("2F001A0001000000"), "585#60001A0000000000");  // 0x1A00:0 = 1
  EXPECT_EQ(Sdo("2F001802FE000000"), "585#6000180200000000");  // transmission type 254
  EXPECT_EQ(Sdo("2B00180564000000"), "585#6000180500000000");  // event timer 100 ms
  EXPECT_EQ(Sdo("2300180185010000"), "585#6000180100000000");  // valid
  // Changing the mapping while valid is refused with 0x08000022.
  EXPECT_EQ(Sdo("2F001A0000000000"), "585#80001A0022000008");
  ASSERT_EQ(Cansend(kIface, "000#0105"), 0);
  EXPECT_EQ(dump_.NextStartingWith("185#", 2s), "185#00");  // error register = 0
  EXPECT_EQ(dump_.NextStartingWith("185#", 2s), "185#00");  // again, from the event timer
}

TEST_F(GatewaydTest, SurvivesStormOnItsOwnCobIds_AndStillAnswers) {
  StartDaemon({"--heartbeat-ms", "0"});
  for (const char* id : {"605", "205", "305", "080"}) {
    EXPECT_EQ(RunCommand(
                  {"cangen", kIface, "-I", id, "-L", "r", "-D", "r", "-g", "0", "-n", "5000"}, 60s),
              0);
  }
  EXPECT_FALSE(gw_->Wait(0ms).has_value()) << "daemon died during the storm";
  // Let the answers to the storm drain out of candump's pipe: wait for a quiet bus.
  int drained = 0;
  while (!dump_.NextFrame(500ms).empty())
    ++drained;
  EXPECT_GT(drained, 0) << "the storm never reached candump";
  // A transfer the storm may have left open is restarted by a new initiate.
  EXPECT_EQ(Sdo("4000100000000000"), "585#4300100092010200");
}

TEST_F(GatewaydTest, StoreSurvivesRestart_CorruptFileRefused_LoadRestoresDefaults) {
  const std::string store = "/tmp/tvs-gatewayd-store-test.bin";
  std::remove(store.c_str());
  StartDaemon({"--heartbeat-ms", "0", "--store", store});
  EXPECT_EQ(Sdo("2B171000FA000000"), "585#6017100000000000");  // 0x1017 = 250 ms
  EXPECT_EQ(Sdo("2310100173617665"), "585#6010100100000000");  // 0x1010:1 = "save"
  EXPECT_EQ(Sdo("2310100100000000"), "585#8010100120000008");  // wrong signature: 0x08000020
  gw_->Signal(SIGTERM);
  ASSERT_EQ(gw_->Wait(10s), 0);

  StartDaemon({"--heartbeat-ms", "0", "--store", store});
  EXPECT_EQ(Sdo("4017100000000000"), "585#4B171000FA000000");  // stored value came back
  gw_->Signal(SIGTERM);
  ASSERT_EQ(gw_->Wait(10s), 0);

  // Flip one byte in the middle of the stored set: the CRC refuses it, defaults apply.
  {
    std::fstream f(store, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(0, std::ios::end);
    const auto size = static_cast<long>(f.tellg());
    ASSERT_GT(size, 8);
    f.seekg(size / 2);
    char c = 0;
    f.read(&c, 1);
    f.seekp(size / 2);
    c = static_cast<char>(c ^ 0x5A);
    f.write(&c, 1);
  }
  StartDaemon({"--heartbeat-ms", "0", "--store", store});
  EXPECT_EQ(Sdo("4017100000000000"), "585#4B17100000000000");  // default again
  bool warned = false;
  gw_->Signal(SIGTERM);
  while (auto line = gw_->ReadLine(5s)) {
    if (line->find("refused stored parameters") != std::string::npos)
      warned = true;
  }
  EXPECT_TRUE(warned) << "no log line for the refused file";
  ASSERT_EQ(gw_->Wait(10s), 0);

  // "load" removes the stored set: defaults at the next start.
  StartDaemon({"--heartbeat-ms", "0", "--store", store});
  EXPECT_EQ(Sdo("2B171000FA000000"), "585#6017100000000000");
  EXPECT_EQ(Sdo("2310100173617665"), "585#6010100100000000");  // save 250 again
  EXPECT_EQ(Sdo("231110016C6F6164"), "585#6011100100000000");  // 0x1011:1 = "load"
  gw_->Signal(SIGTERM);
  ASSERT_EQ(gw_->Wait(10s), 0);
  StartDaemon({"--heartbeat-ms", "0", "--store", store});
  EXPECT_EQ(Sdo("4017100000000000"), "585#4B17100000000000");
  std::remove(store.c_str());
}

TEST_F(GatewaydTest, MissingInterface_ExitsWithClearMessage) {
  std::string out;
  EXPECT_EQ(RunCommand({std::string(GW_BIN_DIR) + "/tvs-gatewayd", "--can", "nosuch0"}, 10s, &out),
            69);
  EXPECT_NE(out.find("No such device (ENODEV)"), std::string::npos) << out;
}

// Every cansend line of the README's cheat-sheet is run, in order, and each one that says
// what it answers (`cansend vcan0 601#...   # -> 581#...`) is checked, so the sheet cannot
// rot.
TEST_F(GatewaydTest, ReadmeCheatSheet_LinesAnswerAsDocumented) {
  std::ifstream readme(std::string(GW_SOURCE_DIR) + "/README.md");
  std::stringstream text;
  text << readme.rdbuf();
  const std::regex line_re(
      R"(cansend vcan0 ([0-9A-Fa-f]{3}#[0-9A-Fa-fR]*)(\s+# -> ([0-9A-F]{3}#[0-9A-F]*))?)");
  std::string s = text.str();
  int checked = 0;
  // The sheet talks to node 1, the simulated axis behind it.
  gw_ = std::make_unique<Subprocess>(
      testsupport::GatewaydArgv(GW_BIN_DIR, kIface, {"--backend", "sim"}), true);
  ASSERT_EQ(dump_.NextStartingWith("701#", 10s), "701#00");
  for (std::sregex_iterator it(s.begin(), s.end(), line_re), end; it != end; ++it) {
    const std::string request = (*it)[1];
    const std::string answer = (*it)[3];
    ASSERT_EQ(Cansend(kIface, request), 0) << request;
    if (answer.empty()) {
      // An unchecked line (NMT start, reset): let it take effect before the next one.
      std::this_thread::sleep_for(500ms);
      continue;
    }
    EXPECT_EQ(dump_.NextStartingWith(answer.substr(0, 4), 5s), answer) << request;
    ++checked;
  }
  EXPECT_GE(checked, 13) << "README cheat-sheet lost its checked lines";
}

}  // namespace
}  // namespace tvs
