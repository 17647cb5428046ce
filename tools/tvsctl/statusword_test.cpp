#include "tools/tvsctl/statusword.h"

#include <gtest/gtest.h>

namespace tvs::tvsctl {
namespace {

TEST(Statusword, DecodeState_EposCodes_GiveCia402States) {
  // Typical EPOS2 words (CiA 402 state table) and EPOS4 target reached 0x0437.
  EXPECT_EQ(DecodeState(0x0000), Cia402State::kNotReadyToSwitchOn);
  EXPECT_EQ(DecodeState(0x0140), Cia402State::kSwitchOnDisabled);
  EXPECT_EQ(DecodeState(0x0121), Cia402State::kReadyToSwitchOn);
  EXPECT_EQ(DecodeState(0x0123), Cia402State::kSwitchedOn);
  EXPECT_EQ(DecodeState(0x4123), Cia402State::kSwitchedOn);
  EXPECT_EQ(DecodeState(0x0137), Cia402State::kOperationEnabled);
  EXPECT_EQ(DecodeState(0x0437), Cia402State::kOperationEnabled);
  EXPECT_EQ(DecodeState(0x0117), Cia402State::kQuickStopActive);
  EXPECT_EQ(DecodeState(0x011F), Cia402State::kFaultReactionActive);
  EXPECT_EQ(DecodeState(0x010F), Cia402State::kFaultReactionActive);
  EXPECT_EQ(DecodeState(0x0108), Cia402State::kFault);
  EXPECT_EQ(DecodeState(0x0001), Cia402State::kUnknown);
}

TEST(Statusword, DescribeStatusword_OperationEnabledTargetReached_ExactString) {
  EXPECT_EQ(DescribeStatusword(0x0637, kModeProfilePosition),
            "0x0637 Operation enabled [ready-to-switch-on switched-on operation-enabled "
            "voltage-enabled quick-stop remote target-reached]");
}

TEST(Statusword, DescribeStatusword_SwitchOnDisabled_ExactString) {
  EXPECT_EQ(DescribeStatusword(0x0240, 0), "0x0240 Switch on disabled [switch-on-disabled remote]");
}

TEST(Statusword, DescribeBits_ModeSpecificNames) {
  EXPECT_EQ(DescribeBits(0x3000, kModeProfilePosition), "set-point-ack following-error");
  EXPECT_EQ(DescribeBits(0x3000, kModeProfileVelocity), "speed-zero max-slippage");
  EXPECT_EQ(DescribeBits(0x3000, kModeHoming), "homing-attained homing-error");
  EXPECT_EQ(DescribeBits(0x3000, 0), "bit12 bit13");
  EXPECT_EQ(DescribeBits(0xC988, 0), "fault warning bit8 internal-limit bit14 bit15");
  EXPECT_EQ(DescribeBits(0x0000, 0), "");
}

TEST(Statusword, StateName_AllStates) {
  EXPECT_EQ(StateName(Cia402State::kNotReadyToSwitchOn), "Not ready to switch on");
  EXPECT_EQ(StateName(Cia402State::kReadyToSwitchOn), "Ready to switch on");
  EXPECT_EQ(StateName(Cia402State::kSwitchedOn), "Switched on");
  EXPECT_EQ(StateName(Cia402State::kQuickStopActive), "Quick stop active");
  EXPECT_EQ(StateName(Cia402State::kFaultReactionActive), "Fault reaction active");
  EXPECT_EQ(StateName(Cia402State::kFault), "Fault");
  EXPECT_EQ(StateName(Cia402State::kUnknown), "Unknown state");
}

TEST(Statusword, ModeName_StandardManufacturerAndUnknown) {
  EXPECT_EQ(ModeName(1), "profile position");
  EXPECT_EQ(ModeName(3), "profile velocity");
  EXPECT_EQ(ModeName(6), "homing");
  EXPECT_EQ(ModeName(0), "no mode");
  EXPECT_EQ(ModeName(-1), "EPOS2 position mode");
  EXPECT_EQ(ModeName(42), "mode 42");
}

TEST(Statusword, DecodeHomingStatus_Mask0x3400) {
  EXPECT_EQ(DecodeHomingStatus(0x0237), HomingStatus::kInProgress);
  EXPECT_EQ(DecodeHomingStatus(0x0637), HomingStatus::kInterrupted);
  EXPECT_EQ(DecodeHomingStatus(0x1237), HomingStatus::kAttained);
  EXPECT_EQ(DecodeHomingStatus(0x1637), HomingStatus::kDone);
  EXPECT_EQ(DecodeHomingStatus(0x2237), HomingStatus::kErrorMoving);
  EXPECT_EQ(DecodeHomingStatus(0x2637), HomingStatus::kErrorStandstill);
  EXPECT_EQ(DecodeHomingStatus(0x3237), HomingStatus::kUndefined);
  EXPECT_EQ(Describe(HomingStatus::kDone), "homing done");
}

}  // namespace
}  // namespace tvs::tvsctl
