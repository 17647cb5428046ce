// python canopen's BaseNode402 (canopen.profiles.p402), replayed frame by frame against
// tvs-gatewayd --backend sim as node 7 (docs/masters.md, label `vcan`).
//
// The rules the model follows (docs/masters.md "python canopen"):
// - every SDO has 0.3 s (SdoClient.RESPONSE_TIMEOUT), then python sends it once more
//   (MAX_RETRIES 1) and fails after another 0.3 s; a retry is printed, not failed;
// - setup_402_state_machine() reads the PDO configuration by SDO (RPDO1-4, then TPDO1-4:
//   COB-ID, transmission type, for types >= 254 the inhibit time / event timer / SYNC start
//   value the EDS has, then the mapping count and entries);
// - with our defaults (RPDO1 = 0x6040; TPDO1 = 0x6041, event-driven) the controlword goes in
//   RPDO1, `statusword` is the value of the newest TPDO, and check_statusword() reads 0x6041
//   by SDO (the TPDO is not periodic); a state change is one controlword and a poll of at
//   most 0.4 s, 0.8 s for the whole walk;
// - op_mode: 0x6502 by SDO, 0x6060 by SDO, then 0x6061 by SDO until it matches, 0.5 s;
// - homing(): op_mode = HOMING, state = OPERATION ENABLED, controlword 0x1F, one
//   check_statusword(), then classify the statusword every 10 ms under mask 0x3400.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "protocol/can_frame.h"
#include "tests/masters/can_master.h"
#include "tests/masters/master_fixture.h"

namespace tvs::masters {
namespace {

constexpr auto kSdoTimeout = 300ms;         // SdoClient.RESPONSE_TIMEOUT
constexpr auto kStepTimeout = 400ms;        // TIMEOUT_SWITCH_STATE_SINGLE
constexpr auto kWalkTimeout = 800ms;        // TIMEOUT_SWITCH_STATE_FINAL
constexpr auto kOpModeTimeout = 500ms;      // TIMEOUT_SWITCH_OP_MODE
constexpr auto kHomingTimeout = 30s;        // TIMEOUT_HOMING_DEFAULT
constexpr auto kCheckStateInterval = 10ms;  // INTERVAL_CHECK_STATE

class BaseNode402 {
 public:
  explicit BaseNode402(CanMaster& m)
      : m_(m), tpdo_(m, {{0x180u + kNode, 0, 2, 0x6041}, {0x280u + kNode, 0, 2, 0x6041}}) {}

  const TpdoCopy& tpdo() const { return tpdo_; }
  /// Failures of the master's own rules (an SDO unanswered after its retry, a wrong answer).
  const std::string& failures() const { return failures_; }
  /// Requests python resent because the first 0.3 s passed without an answer.
  const std::string& retries() const { return retries_; }

  /// SdoClient.request_response: the request, 0.3 s, then once more (MAX_RETRIES 1).
  std::string Request(const std::string& data) {
    std::string got = m_.Sdo(data, kSdoTimeout);
    if (got.empty()) {
      retries_ += "607#" + data + " resent after 0.3 s\n";
      got = m_.Sdo(data, kSdoTimeout);
    }
    return got;
  }

  /// node.sdo[index][sub].raw read; the answer must be an expedited upload of `bytes`.
  std::optional<uint32_t> SdoRead(uint16_t index, uint8_t sub, int bytes) {
    const std::string got = Request(SdoUpload(index, sub));
    auto f = protocol::ParseCanFrame(got);
    const uint8_t cmd = bytes == 1 ? 0x4F : bytes == 2 ? 0x4B : 0x43;
    if (got.empty() || !f.has_value() || f.value().data[0] != cmd) {
      Fail("SDO upload 0x" + Hex16(index) + ":" + std::to_string(sub) + " answered '" + got + "'");
      return std::nullopt;
    }
    return Le(f.value(), 4, bytes);
  }
  /// node.sdo[index][sub].raw = value.
  bool SdoWrite(uint16_t index, uint8_t sub, uint32_t value, int bytes) {
    const std::string got = Request(SdoDownload(index, sub, value, bytes));
    if (got != SdoDownloadOk(kNode, index, sub)) {
      Fail("SDO download 0x" + Hex16(index) + ":" + std::to_string(sub) + " answered '" + got +
           "'");
      return false;
    }
    return true;
  }

  /// setup_402_state_machine(): the PDO configuration read, exactly our defaults.
  void Setup402StateMachine() {
    for (int n = 0; n < 4; ++n)
      ReadPdo(0x1400 + n, 0x1600 + n, /*tpdo=*/false, n);
    for (int n = 0; n < 4; ++n)
      ReadPdo(0x1800 + n, 0x1A00 + n, /*tpdo=*/true, n);
  }

  /// node.controlword = cw: RPDO1 (0x6040 is its first object).
  void Controlword(uint16_t cw) {
    CanFrame f;
    f.id = 0x200u + kNode;
    f.len = 2;
    f.data[0] = cw & 0xFF;
    f.data[1] = cw >> 8;
    m_.Send(f);
    controlword_ = cw;
  }
  uint16_t statusword() const { return tpdo_.statusword(); }
  PowerState state() const { return DecodePowerState(statusword()); }

  /// check_statusword(): the TPDO is event-driven, so 0x6041 by SDO.
  void CheckStatusword() { SdoRead(0x6041, 0, 2); }

  /// node.state = target; false when python would raise 'Timeout when trying to change state'.
  bool SetState(PowerState target) {
    const auto end = Clock::now() + kWalkTimeout;
    while (state() != target) {
      const PowerState next = NextState(state(), target);
      if (ChangeState(next))
        continue;
      if (Clock::now() > end)
        return false;
      CheckStatusword();
    }
    return true;
  }

  /// reset_from_fault(): 0x0000, then the 0x0080 edge, polled.
  bool ResetFromFault() {
    if (state() != PowerState::kFault)
      return true;
    Controlword(0x0000);
    Controlword(0x0080);
    const auto end = Clock::now() + kStepTimeout;
    while (state() == PowerState::kFault) {
      if (Clock::now() > end)
        return false;
      CheckStatusword();
    }
    return true;
  }

  /// node.op_mode = mode: 0x6502, 0x6060 by SDO, 0x6061 polled up to 0.5 s.
  bool SetOpMode(int8_t mode) {
    const auto supported = SdoRead(0x6502, 0, 4);
    if (!supported || !(*supported & (1u << (mode - 1))))
      return false;
    if (!SdoWrite(0x6060, 0, static_cast<uint8_t>(mode), 1))
      return false;
    const auto end = Clock::now() + kOpModeTimeout;
    for (;;) {
      const auto m = SdoRead(0x6061, 0, 1);
      if (m && static_cast<int8_t>(*m) == mode)
        return true;
      if (Clock::now() > end) {
        Fail("0x6061 did not echo " + std::to_string(mode) + " in 0.5 s");
        return false;
      }
    }
  }

  /// homing(): true on ATTAINED / TARGET REACHED; `status` gets the last classification.
  bool Homing(std::string* status) {
    if (!SetOpMode(6)) {
      *status = "op mode";
      return false;
    }
    if (!SetState(PowerState::kOperationEnabled)) {
      *status = "state";
      return false;
    }
    Controlword(0x001F);
    start_index_ = m_.log().size();
    CheckStatusword();  // "wait for one extra cycle"
    const auto end = Clock::now() + kHomingTimeout;
    for (;;) {
      *status = Classify(statusword());
      if (*status == "TARGET REACHED" || *status == "ATTAINED")
        return true;
      if (*status != "IN PROGRESS")
        return false;
      if (Clock::now() > end) {
        *status = "timeout";
        return false;
      }
      m_.RunFor(kCheckStateInterval);
    }
  }
  size_t homing_start_index() const { return start_index_; }

  static std::string Classify(uint16_t sw) {
    switch (sw & 0x3400) {
      case 0x0000:
        return "IN PROGRESS";
      case 0x0400:
        return "INTERRUPTED";
      case 0x1000:
        return "ATTAINED";
      case 0x1400:
        return "TARGET REACHED";
      case 0x2000:
        return "ERROR VELOCITY IS NOT ZERO";
      default:
        return "ERROR VELOCITY IS ZERO";
    }
  }

 private:
  void Fail(const std::string& what) {
    if (failures_.size() < 4000)
      failures_ += what + "\n";
  }

  // PdoMap.read(), with the answers our defaults must give.
  void ReadPdo(int com, int map, bool tpdo, int n) {
    const uint32_t base = (tpdo ? 0x180u : 0x200u) + 0x100u * static_cast<uint32_t>(n) + kNode;
    const uint32_t cob = base | (n >= 2 ? 0x80000000u : 0);
    Expect(com, 1, cob, 4);
    Expect(com, 2, 255, 1);
    if (tpdo)
      Expect(com, 3, 0, 2);  // inhibit time
    Expect(com, 5, 0, 2);    // event timer
    if (tpdo)
      Expect(com, 6, 0, 1);  // SYNC start value
    std::vector<uint32_t> entries;
    if (n == 0)
      entries = {tpdo ? 0x60410010u : 0x60400010u};
    if (n == 1)
      entries = tpdo ? std::vector<uint32_t>{0x60410010u, 0x60640020u}
                     : std::vector<uint32_t>{0x60400010u, 0x607A0020u};
    Expect(map, 0, static_cast<uint32_t>(entries.size()), 1);
    for (size_t i = 0; i < entries.size(); ++i)
      Expect(map, static_cast<uint8_t>(i + 1), entries[i], 4);
  }
  void Expect(int index, uint8_t sub, uint32_t value, int bytes) {
    const std::string got = Request(SdoUpload(static_cast<uint16_t>(index), sub));
    const std::string want = SdoUploadOk(kNode, static_cast<uint16_t>(index), sub, value, bytes);
    if (got != want)
      Fail("0x" + Hex16(static_cast<uint32_t>(index)) + ":" + std::to_string(sub) + " answered '" +
           got + "', expected " + want);
  }

  static PowerState NextState(PowerState from, PowerState to) {
    using P = PowerState;
    if (from == P::kFault)
      return P::kSwitchOnDisabled;
    if (to == P::kOperationEnabled || to == P::kSwitchedOn) {
      if (from == P::kSwitchOnDisabled)
        return P::kReadyToSwitchOn;
      if (from == P::kReadyToSwitchOn)
        return P::kSwitchedOn;
      if (from == P::kSwitchedOn)
        return to == P::kSwitchedOn ? P::kSwitchedOn : P::kOperationEnabled;
      if (from == P::kOperationEnabled)
        return P::kSwitchedOn;
    }
    return to;
  }

  // _change_state(): one controlword, then the statusword polled for 0.4 s.
  bool ChangeState(PowerState to) {
    using P = PowerState;
    const P from = state();
    uint16_t cw = 0;
    if (from == P::kFault && to == P::kSwitchOnDisabled) {
      return ResetFromFault();
    } else if (to == P::kReadyToSwitchOn) {
      cw = 0x0006;  // shutdown
    } else if (to == P::kSwitchedOn) {
      cw = 0x0007;  // switch on / disable operation
    } else if (to == P::kOperationEnabled) {
      cw = 0x000F;
    } else if (to == P::kSwitchOnDisabled) {
      cw = 0x0000;
    } else {
      return false;
    }
    Controlword(cw);
    const auto end = Clock::now() + kStepTimeout;
    while (state() != to) {
      if (Clock::now() > end)
        return false;
      CheckStatusword();
    }
    return true;
  }

  CanMaster& m_;
  TpdoCopy tpdo_;
  uint16_t controlword_ = 0;
  size_t start_index_ = 0;
  std::string failures_;
  std::string retries_;
};

class PythonCanopen : public MasterFixture {
 protected:
  void SetUp() override {
    MasterFixture::SetUp();
    ASSERT_NO_FATAL_FAILURE(StartDaemon());
    node_ = std::make_unique<BaseNode402>(*bus_);
    // The usual script: reset communication, wait for the boot-up, setup_402_state_machine()
    // in pre-operational, NMT start.
    bus_->Send("000#8207");
    ASSERT_TRUE(bus_->WaitFrame("707#00", 5s));
    node_->Setup402StateMachine();
    ASSERT_EQ(node_->failures(), "");
    bus_->Send("000#0107");
    ASSERT_TRUE(bus_->RunUntil([&] { return node_->statusword() == 0x0240; }, 5s))
        << "TPDO1 0x0240 after NMT start";
  }
  void TearDown() override {
    if (node_ && !node_->retries().empty())
      std::printf("python canopen retried:\n%s", node_->retries().c_str());
    node_.reset();
    MasterFixture::TearDown();
  }
  std::unique_ptr<BaseNode402> node_;
};

TEST_F(PythonCanopen, StateWalk_EnableDisableEnable_EachStepWithinItsTimeout) {
  const size_t from = bus_->log().size();
  ASSERT_TRUE(node_->SetState(PowerState::kOperationEnabled)) << bus_->Describe(from);
  ASSERT_TRUE(node_->SetState(PowerState::kSwitchedOn)) << bus_->Describe(from);
  ASSERT_TRUE(node_->SetState(PowerState::kSwitchOnDisabled)) << bus_->Describe(from);
  ASSERT_TRUE(node_->SetState(PowerState::kOperationEnabled)) << bus_->Describe(from);
  EXPECT_EQ(node_->failures(), "");
  // The SDO answer of 0x6041 agrees with the newest TPDO (python issue #554).
  const auto sw = node_->SdoRead(0x6041, 0, 2);
  ASSERT_TRUE(sw);
  EXPECT_EQ(*sw, node_->statusword());
}

TEST_F(PythonCanopen, OpMode_EachSupportedModeEchoedBy6061Within500ms) {
  ASSERT_TRUE(node_->SetState(PowerState::kOperationEnabled));
  for (int8_t mode : {1, 3, 6, 1}) {
    EXPECT_TRUE(node_->SetOpMode(mode)) << int{mode} << "\n" << node_->failures();
    EXPECT_EQ(node_->state(), PowerState::kOperationEnabled);
  }
  // python canopen's NO MODE (#183): 0 accepted and read back.
  EXPECT_TRUE(node_->SdoWrite(0x6060, 0, 0, 1)) << node_->failures();
  EXPECT_EQ(node_->SdoRead(0x6061, 0, 1), 0u);
  EXPECT_EQ(node_->failures(), "");
}

TEST_F(PythonCanopen, Homing_TwentyTimesInARow_SucceedsEveryTimeNeverInterrupted) {
  for (int run = 0; run < 20; ++run) {
    const size_t from = bus_->log().size();
    // Leave Operation Enabled between runs (the next walk gives the 0x0F -> 0x1F edge).
    ASSERT_TRUE(node_->SetState(PowerState::kSwitchedOn)) << "run " << run;
    std::string status;
    const bool ok = node_->Homing(&status);
    EXPECT_TRUE(ok) << "run " << run << ": homing() returned False, status " << status
                    << ", statusword 0x" << Hex16(node_->statusword()) << "\n"
                    << node_->failures() << bus_->Describe(from);
    // No statusword after the start edge (TPDO or SDO answer) reads INTERRUPTED before
    // attained.
    bool attained = false;
    for (size_t i = node_->homing_start_index(); i < bus_->log().size() && !attained; ++i) {
      const BusEvent& e = bus_->log()[i];
      uint16_t sw = 0;
      if (!e.sent && (e.frame.id == 0x187 || e.frame.id == 0x287))
        sw = static_cast<uint16_t>(Le(e.frame, 0, 2));
      else if (!e.sent && e.frame.id == 0x587 && e.frame.data[0] == 0x4B &&
               e.frame.data[1] == 0x41 && e.frame.data[2] == 0x60)
        sw = static_cast<uint16_t>(Le(e.frame, 4, 2));
      else
        continue;
      if (sw & 0x1000) {
        attained = true;
        break;
      }
      EXPECT_NE(sw & 0x3400, 0x0400) << "run " << run << ": " << protocol::ToString(e.frame);
    }
    if (!ok)
      break;
    // Method 37: the axis did not move and reads 0 (home offset 0), at rest.
    EXPECT_EQ(node_->SdoRead(0x6064, 0, 4), 0u) << "run " << run;
    const auto v = node_->SdoRead(0x606C, 0, 4);
    ASSERT_TRUE(v);
    EXPECT_LE(std::abs(static_cast<int32_t>(*v)), 30) << "0x606C after homing, run " << run;
    const auto vs = node_->SdoRead(0x6069, 0, 4);
    ASSERT_TRUE(vs);
    // 30 rpm of a 4096-count revolution, in counts/s.
    EXPECT_LE(std::abs(static_cast<int32_t>(*vs)), 2048) << "0x6069 after homing, run " << run;
  }
  EXPECT_EQ(node_->failures(), "");
}

TEST_F(PythonCanopen, ProfilePositionHelper_TargetEdgeAckThenReached) {
  ASSERT_TRUE(node_->SetOpMode(1)) << node_->failures();
  ASSERT_TRUE(node_->SetState(PowerState::kOperationEnabled));
  for (int32_t target : {4096, -2048, 0}) {
    const size_t from = bus_->log().size();
    ASSERT_TRUE(node_->SdoWrite(0x607A, 0, static_cast<uint32_t>(target), 4));
    node_->Controlword(0x000F);
    node_->Controlword(0x001F);
    // Wait for bit 12 (set-point acknowledge), polling as check_statusword() does.
    const auto ack_end = Clock::now() + 2s;
    while (!(node_->statusword() & 0x1000) && Clock::now() < ack_end)
      node_->CheckStatusword();
    ASSERT_TRUE(node_->statusword() & 0x1000) << "no set-point acknowledge\n"
                                              << bus_->Describe(from);
    node_->Controlword(0x000F);
    const auto reach_end = Clock::now() + 10s;
    while (!(node_->statusword() & 0x0400) && Clock::now() < reach_end)
      node_->CheckStatusword();
    ASSERT_TRUE(node_->statusword() & 0x0400) << "no target reached\n" << bus_->Describe(from);
    const auto pos = node_->SdoRead(0x6064, 0, 4);
    ASSERT_TRUE(pos);
    EXPECT_LE(std::abs(static_cast<int32_t>(*pos) - target), 4) << "target " << target;
  }
  EXPECT_EQ(node_->failures(), "");
}

}  // namespace
}  // namespace tvs::masters
