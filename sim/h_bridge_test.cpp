#include "sim/h_bridge.h"

#include <gtest/gtest.h>

namespace tvs::sim {
namespace {

PwmInput Drive(bool negative, uint8_t magnitude) { return {false, negative, magnitude}; }

double Terminal(const HBridge& bridge, const PwmInput& pwm, double current_A, double back_emf_V) {
  return bridge.Drive(pwm, current_A, back_emf_V).TerminalVoltage(current_A);
}

TEST(HBridge, Duty_SevenBitMagnitude_IsLevelOver128) {
  const HBridge bridge;
  EXPECT_EQ(bridge.Duty(Drive(false, 0)), 0.0);
  EXPECT_EQ(bridge.Duty(Drive(false, 64)), 0.5);
  EXPECT_EQ(bridge.Duty(Drive(true, 127)), 127.0 / 128.0);
  EXPECT_EQ(bridge.Duty(Drive(false, 200)), 1.0);  // clamps at full duty
  EXPECT_EQ(bridge.Duty(PwmInput{true, false, 100}), 0.0);
}

TEST(HBridge, FullDuty_NoCurrent_IsSupplyMinusOffset) {
  const HBridge bridge;
  const HBridge::Output out = bridge.Drive(Drive(false, 128), 0.0, 0.0);
  EXPECT_DOUBLE_EQ(out.TerminalVoltage(0.0), 12.0 - 1.4);
  EXPECT_EQ(out.series_Ohm, 1.15);  // the drop's linear part, exact in the motor's ZOH
  EXPECT_EQ(out.conduction, HBridge::Conduction::kDriven);
}

TEST(HBridge, FullDuty_DropMatchesDatasheetTypicalAt1And2Amps) {
  // ST L298 typical total saturation drop: 2.55 V at 1 A, 3.7 V at 2 A (ST L298 datasheet, fit in
  // docs/simulator.md).
  const HBridge bridge;
  EXPECT_NEAR(Terminal(bridge, Drive(false, 128), 1.0, 0.0), 12.0 - 2.55, 1e-12);
  EXPECT_NEAR(Terminal(bridge, Drive(false, 128), 2.0, 0.0), 12.0 - 3.7, 1e-12);
  EXPECT_NEAR(Terminal(bridge, Drive(true, 128), -2.0, 0.0), -(12.0 - 3.7), 1e-12);
}

TEST(HBridge, HalfDuty_IsAverageOfOnAndShortedOffTime) {
  const HBridge bridge;
  // On: 12 − 1.4 − 1.15·0.5 = 10.025 V; off (sink pair short): −1.15·0.5 = −0.575 V.
  EXPECT_NEAR(Terminal(bridge, Drive(false, 64), 0.5, 5.0), 0.5 * 10.025 - 0.5 * 0.575, 1e-12);
}

TEST(HBridge, NegativeSign_MirrorsPositive) {
  const HBridge bridge;
  EXPECT_DOUBLE_EQ(Terminal(bridge, Drive(true, 100), -0.3, 0.0),
                   -Terminal(bridge, Drive(false, 100), 0.3, 0.0));
}

TEST(HBridge, DrivenAgainstCurrent_ReturnsThroughDiodesAtSupplyPlusTwoVf) {
  const HBridge bridge;
  EXPECT_DOUBLE_EQ(Terminal(bridge, Drive(false, 128), -0.5, 0.0), 12.0 + 2.0);
  // Half duty: half the time at 14 V, half shorted through the sink pair (−1.15 Ω·i).
  EXPECT_DOUBLE_EQ(Terminal(bridge, Drive(false, 64), -0.5, 0.0), 0.5 * 14.0 + 0.5 * 1.15 * 0.5);
}

TEST(HBridge, ZeroDuty_ShortsMotorLikeABrake) {
  const HBridge bridge;
  EXPECT_DOUBLE_EQ(Terminal(bridge, Drive(false, 0), 0.4, 3.0), -1.15 * 0.4);
}

TEST(HBridge, MotorOff_WithCurrent_DecaysThroughDiodesIntoSupply) {
  const HBridge bridge;
  const PwmInput off{true, false, 0};
  HBridge::Output out = bridge.Drive(off, 0.7, 2.0);
  EXPECT_DOUBLE_EQ(out.TerminalVoltage(0.7), -14.0);
  EXPECT_EQ(out.conduction, HBridge::Conduction::kDiodeDecay);
  out = bridge.Drive(off, -0.7, 2.0);
  EXPECT_DOUBLE_EQ(out.TerminalVoltage(-0.7), 14.0);
  EXPECT_EQ(out.conduction, HBridge::Conduction::kDiodeDecay);
}

TEST(HBridge, MotorOff_NoCurrent_TerminalsFloatAtBackEmf) {
  const HBridge bridge;
  const HBridge::Output out = bridge.Drive(PwmInput{true, true, 127}, 0.0, -3.25);
  EXPECT_DOUBLE_EQ(out.TerminalVoltage(0.0), -3.25);
  EXPECT_EQ(out.conduction, HBridge::Conduction::kOpen);
}

}  // namespace
}  // namespace tvs::sim
