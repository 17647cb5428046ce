// The maxon EPOS Command Library (EposCmd, VCS_* functions) as a Maxon user scripts it,
// replayed as the SDOs each function sends on CAN, against tvs-gatewayd --backend sim as
// node 7 (docs/masters.md "EPOS command library", label `vcan`). Everything is an expedited
// SDO with the library's protocol-stack timeout (500 ms here); the statusword is polled by
// SDO, never taken from a PDO.
#include <gtest/gtest.h>

#include <cstdlib>
#include <optional>
#include <string>

#include "protocol/can_frame.h"
#include "tests/masters/can_master.h"
#include "tests/masters/master_fixture.h"

namespace tvs::masters {
namespace {

constexpr auto kSdoTimeout = 500ms;

class EposCmd {
 public:
  explicit EposCmd(CanMaster& m) : m_(m) {}

  const std::string& failures() const { return failures_; }

  void Write(uint16_t index, uint8_t sub, uint32_t value, int bytes) {
    const std::string got = m_.Sdo(SdoDownload(index, sub, value, bytes), kSdoTimeout);
    if (got != SdoDownloadOk(kNode, index, sub))
      Fail("write 0x" + Hex16(index) + ":" + std::to_string(sub) + " answered '" + got + "'");
  }
  std::optional<uint32_t> Read(uint16_t index, uint8_t sub, int bytes) {
    const std::string got = m_.Sdo(SdoUpload(index, sub), kSdoTimeout);
    auto f = protocol::ParseCanFrame(got);
    const uint8_t cmd = bytes == 1 ? 0x4F : bytes == 2 ? 0x4B : 0x43;
    if (!f.has_value() || f.value().data[0] != cmd) {
      Fail("read 0x" + Hex16(index) + ":" + std::to_string(sub) + " answered '" + got + "'");
      return std::nullopt;
    }
    return Le(f.value(), 4, bytes);
  }
  uint16_t Statusword() { return static_cast<uint16_t>(Read(0x6041, 0, 2).value_or(0)); }

  // --- The library's functions, as the objects they write, in order.
  /// VCS_SetEnableState: shutdown, then switch on + enable operation.
  void SetEnableState() {
    Write(0x6040, 0, 0x0006, 2);
    Write(0x6040, 0, 0x000F, 2);
  }
  /// VCS_GetEnableState: statusword says Operation Enabled.
  bool GetEnableState() { return DecodePowerState(Statusword()) == PowerState::kOperationEnabled; }
  /// VCS_SetDisableState: shutdown.
  void SetDisableState() { Write(0x6040, 0, 0x0006, 2); }
  /// VCS_GetFaultState: statusword bit 3.
  bool GetFaultState() { return Statusword() & 0x0008; }
  /// VCS_ClearFault: fault reset (bit 7).
  void ClearFault() { Write(0x6040, 0, 0x0080, 2); }
  /// VCS_ActivateProfilePositionMode / ProfileVelocityMode / HomingMode: 0x6060.
  void ActivateMode(int8_t mode) { Write(0x6060, 0, static_cast<uint8_t>(mode), 1); }
  /// VCS_SetPositionProfile(velocity, acceleration, deceleration).
  void SetPositionProfile(uint32_t rpm, uint32_t acc, uint32_t dec) {
    Write(0x6081, 0, rpm, 4);
    Write(0x6083, 0, acc, 4);
    Write(0x6084, 0, dec, 4);
  }
  /// VCS_MoveToPosition(target, absolute, immediately): 0x607A, then the controlword with
  /// bit 4 low and then high (the new set-point edge), bit 6 = relative, bit 5 = immediately.
  void MoveToPosition(int32_t target, bool absolute, bool immediately) {
    Write(0x607A, 0, static_cast<uint32_t>(target), 4);
    const uint16_t cw = 0x000F | (absolute ? 0 : 0x0040) | (immediately ? 0x0020 : 0);
    Write(0x6040, 0, cw, 2);
    Write(0x6040, 0, cw | 0x0010, 2);
  }
  /// VCS_WaitForTargetReached(timeout): statusword bit 10 polled.
  bool WaitForTargetReached(std::chrono::milliseconds timeout) {
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end) {
      if (Statusword() & 0x0400)
        return true;
    }
    return false;
  }
  /// VCS_HaltPositionMovement / VCS_HaltVelocityMovement: halt bit.
  void Halt() { Write(0x6040, 0, 0x010F, 2); }
  /// VCS_SetVelocityProfile(acceleration, deceleration).
  void SetVelocityProfile(uint32_t acc, uint32_t dec) {
    Write(0x6083, 0, acc, 4);
    Write(0x6084, 0, dec, 4);
  }
  /// VCS_MoveWithVelocity(rpm): 0x60FF, then enable operation (halt clear).
  void MoveWithVelocity(int32_t rpm) {
    Write(0x60FF, 0, static_cast<uint32_t>(rpm), 4);
    Write(0x6040, 0, 0x000F, 2);
  }
  /// VCS_SetHomingParameter (the CiA 402 part): acceleration, speeds, home offset.
  void SetHomingParameter(uint32_t acc, uint32_t speed_switch, uint32_t speed_index, int32_t off) {
    Write(0x609A, 0, acc, 4);
    Write(0x6099, 1, speed_switch, 4);
    Write(0x6099, 2, speed_index, 4);
    Write(0x607C, 0, static_cast<uint32_t>(off), 4);
  }
  /// VCS_FindHome(method): 0x6098, then the start edge.
  void FindHome(int8_t method) {
    Write(0x6098, 0, static_cast<uint8_t>(method), 1);
    Write(0x6040, 0, 0x000F, 2);
    Write(0x6040, 0, 0x001F, 2);
  }
  /// VCS_WaitForHomingAttained(timeout): bit 12 (attained), bit 13 = error.
  bool WaitForHomingAttained(std::chrono::milliseconds timeout) {
    const auto end = Clock::now() + timeout;
    while (Clock::now() < end) {
      const uint16_t sw = Statusword();
      if (sw & 0x2000)
        return false;
      if (sw & 0x1000)
        return true;
    }
    return false;
  }
  /// VCS_GetPositionIs / VCS_GetVelocityIs.
  int32_t PositionIs() { return static_cast<int32_t>(Read(0x6064, 0, 4).value_or(0x7FFFFFFF)); }
  int32_t VelocityIs() { return static_cast<int32_t>(Read(0x606C, 0, 4).value_or(0x7FFFFFFF)); }

 private:
  void Fail(const std::string& what) {
    if (failures_.size() < 4000)
      failures_ += what + "\n";
  }
  CanMaster& m_;
  std::string failures_;
};

class EposLibrary : public MasterFixture {
 protected:
  void SetUp() override {
    MasterFixture::SetUp();
    ASSERT_NO_FATAL_FAILURE(StartDaemon());
    epos_ = std::make_unique<EposCmd>(*bus_);
    // VCS_OpenDevice does no NMT; a Maxon user starts the node (or it auto-starts).
    bus_->Send("000#0107");
    ASSERT_TRUE(bus_->WaitFrame("187#4002", 5s));
  }
  void TearDown() override {
    if (epos_) {
      EXPECT_EQ(epos_->failures(), "");
    }
    epos_.reset();
    MasterFixture::TearDown();
  }
  std::unique_ptr<EposCmd> epos_;
};

TEST_F(EposLibrary, EnableState_FaultAndClearFault_EnableAgain) {
  // The software limit is configuration: written before enabling (refused in Operation
  // Enabled with 0x08000022, as for the PDO layout).
  epos_->Write(0x607D, 2, 2000, 4);
  epos_->SetEnableState();
  EXPECT_TRUE(epos_->GetEnableState());
  EXPECT_FALSE(epos_->GetFaultState());
  // A fault: a target beyond the software limit.
  epos_->ActivateMode(1);
  epos_->MoveToPosition(5000, true, true);
  ASSERT_TRUE(bus_->WaitFrame("087#1286210000000000", 5s));
  ASSERT_TRUE(bus_->PollUntil([&] { return epos_->GetFaultState(); }, 5s));
  // Bit 3 is set in Fault Reaction Active too; the reset edge counts only in Fault (CiA 402
  // transition 15), so a script waits for Fault proper (0x6041 & 0x4F == 0x08).
  ASSERT_TRUE(bus_->PollUntil(
      [&] { return DecodePowerState(epos_->Statusword()) == PowerState::kFault; }, 5s));
  epos_->ClearFault();
  EXPECT_EQ(DecodePowerState(epos_->Statusword()), PowerState::kSwitchOnDisabled);
  EXPECT_EQ(epos_->Read(0x603F, 0, 2), 0u);
  epos_->SetEnableState();
  EXPECT_TRUE(epos_->GetEnableState());
  epos_->SetDisableState();
  EXPECT_EQ(DecodePowerState(epos_->Statusword()), PowerState::kReadyToSwitchOn);
}

TEST_F(EposLibrary, ProfilePosition_AbsoluteRelativeHalt_WaitForTargetReached) {
  epos_->ActivateMode(1);
  epos_->SetPositionProfile(1000, 10000, 10000);
  epos_->SetEnableState();
  epos_->MoveToPosition(4096, /*absolute=*/true, /*immediately=*/true);
  ASSERT_TRUE(epos_->WaitForTargetReached(10s));
  EXPECT_LE(std::abs(epos_->PositionIs() - 4096), 4);
  epos_->MoveToPosition(-1024, /*absolute=*/false, /*immediately=*/true);
  ASSERT_TRUE(epos_->WaitForTargetReached(10s));
  EXPECT_LE(std::abs(epos_->PositionIs() - 3072), 4);
  epos_->MoveToPosition(0, /*absolute=*/true, /*immediately=*/false);
  ASSERT_TRUE(epos_->WaitForTargetReached(10s));
  EXPECT_LE(std::abs(epos_->PositionIs()), 4);
  // A long move, halted on the way: it stops short, bit 10 once standing still.
  epos_->MoveToPosition(400000, /*absolute=*/true, /*immediately=*/true);
  ASSERT_TRUE(bus_->PollUntil([&] { return epos_->PositionIs() > 2000; }, 10s));
  epos_->Halt();
  ASSERT_TRUE(epos_->WaitForTargetReached(10s));
  const int32_t stopped = epos_->PositionIs();
  EXPECT_LT(stopped, 400000);
  EXPECT_LE(std::abs(epos_->VelocityIs()), 30);
  EXPECT_TRUE(epos_->GetEnableState());
}

TEST_F(EposLibrary, ProfileVelocity_MoveWithVelocityThenHalt) {
  epos_->ActivateMode(3);
  epos_->SetVelocityProfile(5000, 5000);
  epos_->SetEnableState();
  epos_->MoveWithVelocity(500);
  ASSERT_TRUE(bus_->PollUntil([&] { return std::abs(epos_->VelocityIs() - 500) <= 20; }, 10s));
  EXPECT_TRUE(epos_->WaitForTargetReached(10s)) << "bit 10 in the velocity window";
  epos_->Halt();
  ASSERT_TRUE(bus_->PollUntil([&] { return std::abs(epos_->VelocityIs()) <= 20; }, 10s));
  EXPECT_TRUE(epos_->WaitForTargetReached(10s)) << "bit 10 once halted";
  epos_->MoveWithVelocity(-300);
  ASSERT_TRUE(bus_->PollUntil([&] { return std::abs(epos_->VelocityIs() + 300) <= 20; }, 10s));
  epos_->Halt();
  ASSERT_TRUE(bus_->PollUntil([&] { return std::abs(epos_->VelocityIs()) <= 20; }, 10s));
}

TEST_F(EposLibrary, Homing_FindHomeMethod37_AttainedAtHomeOffset) {
  epos_->ActivateMode(6);
  epos_->SetHomingParameter(1000, 100, 10, 1000);
  epos_->SetEnableState();
  epos_->FindHome(37);
  ASSERT_TRUE(epos_->WaitForHomingAttained(10s));
  EXPECT_TRUE(epos_->WaitForTargetReached(2s));
  EXPECT_EQ(epos_->PositionIs(), 1000) << "0x6064 = home offset at home (docs/cia402.md)";
  EXPECT_LE(std::abs(epos_->VelocityIs()), 30);
  // Then a move in profile position from the new origin.
  epos_->ActivateMode(1);
  epos_->MoveToPosition(3000, /*absolute=*/true, /*immediately=*/true);
  ASSERT_TRUE(epos_->WaitForTargetReached(10s));
  EXPECT_LE(std::abs(epos_->PositionIs() - 3000), 4);
}

}  // namespace
}  // namespace tvs::masters
