#include "gateway/drive/cia402.h"

#include <gtest/gtest.h>

namespace tvs::gateway {
namespace {

constexpr int16_t kQuickStopRampToSod = 2;  // 0x605A = 2: quick stop ramp -> SOD
constexpr int16_t kQuickStopRampStay = 6;   // 0x605A = 6: quick stop ramp, stay in QSA

// Statusword as the drive composes it in NMT operational (bit 9 remote), no mode flags.
uint16_t Sw(const PowerStateMachine& sm) {
  StatusFlags f;
  f.remote = true;
  return ComposeStatusword(sm.state(), f);
}

PowerStateMachine Started() {
  PowerStateMachine sm;
  (void)sm.Start();
  return sm;
}

PowerStateMachine Enabled() {
  PowerStateMachine sm = Started();
  (void)sm.OnControlword(0x06, kQuickStopRampToSod);
  (void)sm.OnControlword(0x0F, kQuickStopRampToSod);
  return sm;
}

TEST(Cia402Decode, Controlwords_DecodeToCommands) {
  EXPECT_EQ(DecodeControlword(0x0006), Cia402Command::kShutdown);
  EXPECT_EQ(DecodeControlword(0x000E), Cia402Command::kShutdown);  // bit 3 don't care
  EXPECT_EQ(DecodeControlword(0x0007), Cia402Command::kSwitchOn);
  EXPECT_EQ(DecodeControlword(0x000F), Cia402Command::kEnableOperation);
  EXPECT_EQ(DecodeControlword(0x001F), Cia402Command::kEnableOperation);  // + new set-point
  EXPECT_EQ(DecodeControlword(0x010F), Cia402Command::kEnableOperation);  // + halt
  EXPECT_EQ(DecodeControlword(0x0000), Cia402Command::kDisableVoltage);
  EXPECT_EQ(DecodeControlword(0x000D), Cia402Command::kDisableVoltage);
  EXPECT_EQ(DecodeControlword(0x0002), Cia402Command::kQuickStop);
  EXPECT_EQ(DecodeControlword(0x000B), Cia402Command::kQuickStop);
  EXPECT_EQ(DecodeControlword(0x0080), Cia402Command::kFaultReset);
  EXPECT_EQ(DecodeControlword(0x008F), Cia402Command::kFaultReset);
}

TEST(Cia402Statusword, StateBits_MatchStandardPatternsAndMasks) {
  // python canopen / maxon mask-value pairs (CiA 402 power state table).
  EXPECT_EQ(StateBits(PowerState::kNotReadyToSwitchOn) & 0x4F, 0x00);
  EXPECT_EQ(StateBits(PowerState::kSwitchOnDisabled) & 0x4F, 0x40);
  EXPECT_EQ(StateBits(PowerState::kReadyToSwitchOn) & 0x6F, 0x21);
  EXPECT_EQ(StateBits(PowerState::kSwitchedOn) & 0x6F, 0x23);
  EXPECT_EQ(StateBits(PowerState::kOperationEnabled) & 0x6F, 0x27);
  EXPECT_EQ(StateBits(PowerState::kQuickStopActive) & 0x6F, 0x07);
  EXPECT_EQ(StateBits(PowerState::kFaultReactionActive) & 0x4F, 0x0F);
  EXPECT_EQ(StateBits(PowerState::kFault) & 0x4F, 0x08);
}

TEST(Cia402Statusword, Flags_SetTheirBits) {
  StatusFlags f;
  f.warning = true;
  f.target_reached = true;
  f.internal_limit = true;
  f.mode_bit12 = true;
  f.mode_bit13 = true;
  f.manufacturer14 = true;
  f.manufacturer15 = true;
  EXPECT_EQ(ComposeStatusword(PowerState::kOperationEnabled, f), 0xFCB7);
  EXPECT_EQ(ComposeStatusword(PowerState::kOperationEnabled, StatusFlags{}), 0x0037);
}

TEST(PowerStateMachine, Start_Transitions0And1_SwitchOnDisabled) {
  PowerStateMachine sm;
  EXPECT_EQ(Sw(sm), 0x0200);
  const Transition t = sm.Start();
  EXPECT_EQ(t.count, 2);
  EXPECT_EQ(t.numbers[0], 0);
  EXPECT_EQ(t.numbers[1], 1);
  EXPECT_EQ(sm.state(), PowerState::kSwitchOnDisabled);
  EXPECT_EQ(Sw(sm), 0x0240);
  EXPECT_FALSE(sm.Start().happened());
}

TEST(PowerStateMachine, EnableSequence_06_07_0F_GivesEposStatuswords) {
  PowerStateMachine sm = Started();
  Transition t = sm.OnControlword(0x06, kQuickStopRampToSod);
  EXPECT_EQ(t.last(), 2);
  EXPECT_EQ(Sw(sm), 0x0221);
  t = sm.OnControlword(0x07, kQuickStopRampToSod);
  EXPECT_EQ(t.last(), 3);
  EXPECT_EQ(Sw(sm), 0x0233);
  t = sm.OnControlword(0x0F, kQuickStopRampToSod);
  EXPECT_EQ(t.last(), 4);
  EXPECT_EQ(t.from, PowerState::kSwitchedOn);
  EXPECT_EQ(Sw(sm), 0x0237);
}

TEST(PowerStateMachine, Transition3Plus4_0FFromReadyToSwitchOn_OperationEnabled) {
  PowerStateMachine sm = Started();
  (void)sm.OnControlword(0x06, kQuickStopRampToSod);
  const Transition t = sm.OnControlword(0x0F, kQuickStopRampToSod);
  ASSERT_EQ(t.count, 2);
  EXPECT_EQ(t.numbers[0], 3);
  EXPECT_EQ(t.numbers[1], 4);
  EXPECT_EQ(Sw(sm), 0x0237);
}

TEST(PowerStateMachine, Transition5_07InOperationEnabled_SwitchedOn) {
  PowerStateMachine sm = Enabled();
  EXPECT_EQ(sm.OnControlword(0x07, kQuickStopRampToSod).last(), 5);
  EXPECT_EQ(Sw(sm), 0x0233);
}

TEST(PowerStateMachine, Transition6_06InSwitchedOn_ReadyToSwitchOn) {
  PowerStateMachine sm = Started();
  (void)sm.OnControlword(0x06, kQuickStopRampToSod);
  (void)sm.OnControlword(0x07, kQuickStopRampToSod);
  EXPECT_EQ(sm.OnControlword(0x06, kQuickStopRampToSod).last(), 6);
  EXPECT_EQ(Sw(sm), 0x0221);
}

TEST(PowerStateMachine, Transition7_DisableVoltageOrQuickStopInReady_SwitchOnDisabled) {
  PowerStateMachine sm = Started();
  (void)sm.OnControlword(0x06, kQuickStopRampToSod);
  EXPECT_EQ(sm.OnControlword(0x00, kQuickStopRampToSod).last(), 7);
  EXPECT_EQ(Sw(sm), 0x0240);
  (void)sm.OnControlword(0x06, kQuickStopRampToSod);
  EXPECT_EQ(sm.OnControlword(0x02, kQuickStopRampToSod).last(), 7);
  EXPECT_EQ(Sw(sm), 0x0240);
}

TEST(PowerStateMachine, Transition8_06InOperationEnabled_ReadyToSwitchOn) {
  PowerStateMachine sm = Enabled();
  EXPECT_EQ(sm.OnControlword(0x06, kQuickStopRampToSod).last(), 8);
  EXPECT_EQ(Sw(sm), 0x0221);
}

TEST(PowerStateMachine, Transition9_00InOperationEnabled_SwitchOnDisabled) {
  PowerStateMachine sm = Enabled();
  EXPECT_EQ(sm.OnControlword(0x00, kQuickStopRampToSod).last(), 9);
  EXPECT_EQ(Sw(sm), 0x0240);
}

TEST(PowerStateMachine, Transition10_00Or02InSwitchedOn_SwitchOnDisabled) {
  PowerStateMachine sm = Started();
  (void)sm.OnControlword(0x06, kQuickStopRampToSod);
  (void)sm.OnControlword(0x07, kQuickStopRampToSod);
  EXPECT_EQ(sm.OnControlword(0x02, kQuickStopRampToSod).last(), 10);
  EXPECT_EQ(Sw(sm), 0x0240);
}

TEST(PowerStateMachine, Transition11Then12_QuickStopRampOption2_SwitchOnDisabledAfterRamp) {
  PowerStateMachine sm = Enabled();
  EXPECT_EQ(sm.OnControlword(0x02, kQuickStopRampToSod).last(), 11);
  EXPECT_EQ(Sw(sm), 0x0217);
  // 0x0F does not leave QSA with option 2 (transition 16 needs 5..8).
  EXPECT_FALSE(sm.OnControlword(0x0F, kQuickStopRampToSod).happened());
  EXPECT_EQ(sm.OnReactionComplete(kQuickStopRampToSod).last(), 12);
  EXPECT_EQ(Sw(sm), 0x0240);
}

TEST(PowerStateMachine, Transition11And12_QuickStopOption0_CoastsStraightToSod) {
  PowerStateMachine sm = Enabled();
  const Transition t = sm.OnControlword(0x02, 0);
  ASSERT_EQ(t.count, 2);
  EXPECT_EQ(t.numbers[0], 11);
  EXPECT_EQ(t.numbers[1], 12);
  EXPECT_EQ(Sw(sm), 0x0240);
}

TEST(PowerStateMachine, Transition12_DisableVoltageInQuickStopActive_SwitchOnDisabled) {
  PowerStateMachine sm = Enabled();
  (void)sm.OnControlword(0x0B, kQuickStopRampStay);  // 0x000B keeps bit 3
  EXPECT_EQ(sm.state(), PowerState::kQuickStopActive);
  EXPECT_EQ(sm.OnControlword(0x00, kQuickStopRampStay).last(), 12);
  EXPECT_EQ(Sw(sm), 0x0240);
}

TEST(PowerStateMachine, Transition16_EnableInQuickStopActiveOption6_OperationEnabled) {
  PowerStateMachine sm = Enabled();
  (void)sm.OnControlword(0x02, kQuickStopRampStay);
  EXPECT_FALSE(sm.OnReactionComplete(kQuickStopRampStay).happened());  // stays in QSA
  EXPECT_EQ(Sw(sm), 0x0217);
  EXPECT_EQ(sm.OnControlword(0x0F, kQuickStopRampStay).last(), 16);
  EXPECT_EQ(Sw(sm), 0x0237);
}

TEST(PowerStateMachine, Transitions13_14_15_FaultReactionFaultAndResetOnRisingEdge) {
  PowerStateMachine sm = Enabled();
  Transition t = sm.OnFault();
  EXPECT_EQ(t.last(), 13);
  EXPECT_EQ(t.from, PowerState::kOperationEnabled);
  EXPECT_EQ(Sw(sm), 0x021F);
  EXPECT_FALSE(sm.OnFault().happened());  // absorbed while reacting
  EXPECT_FALSE(sm.OnControlword(0x0F, kQuickStopRampToSod).happened());
  EXPECT_EQ(sm.OnReactionComplete(kQuickStopRampToSod).last(), 14);
  EXPECT_EQ(Sw(sm), 0x0208);
  // python canopen: 0x0000 then 0x0080 (rising edge).
  EXPECT_FALSE(sm.OnControlword(0x00, kQuickStopRampToSod).happened());
  t = sm.OnControlword(0x80, kQuickStopRampToSod);
  EXPECT_EQ(t.last(), 15);
  EXPECT_EQ(Sw(sm), 0x0240);
}

TEST(PowerStateMachine, FaultReset_BitHeldHigh_NoSecondReset) {
  PowerStateMachine sm = Enabled();
  (void)sm.OnControlword(0x80, kQuickStopRampToSod);  // bit 7 already high before the fault
  (void)sm.OnFault();
  (void)sm.OnReactionComplete(kQuickStopRampToSod);
  EXPECT_FALSE(sm.OnControlword(0x80, kQuickStopRampToSod).happened());  // no edge
  EXPECT_EQ(sm.state(), PowerState::kFault);
  (void)sm.OnControlword(0x00, kQuickStopRampToSod);
  EXPECT_EQ(sm.OnControlword(0x80, kQuickStopRampToSod).last(), 15);
}

TEST(PowerStateMachine, Fault_FromSwitchOnDisabled_Transition13) {
  PowerStateMachine sm = Started();
  EXPECT_EQ(sm.OnFault().last(), 13);
  EXPECT_EQ(sm.OnReactionComplete(kQuickStopRampToSod).last(), 14);
  EXPECT_EQ(Sw(sm), 0x0208);
}

TEST(PowerStateMachine, UndefinedCommandsInAState_Ignored) {
  PowerStateMachine sm = Started();
  EXPECT_FALSE(sm.OnControlword(0x07, kQuickStopRampToSod).happened());  // SOD: no 3
  EXPECT_FALSE(sm.OnControlword(0x0F, kQuickStopRampToSod).happened());
  EXPECT_EQ(sm.state(), PowerState::kSwitchOnDisabled);
}

}  // namespace
}  // namespace tvs::gateway
