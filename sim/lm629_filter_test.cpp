#include "sim/lm629_filter.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <vector>

namespace tvs::sim {
namespace {

using ::testing::ElementsAre;

// LFIL(control, kp, ki, kd, il) + UDF, as a host would.
Lm629Filter MakeFilter(uint16_t kp, uint16_t ki, uint16_t kd, uint16_t il, uint8_t ds = 0) {
  Lm629Filter f;
  f.LoadControlWord(static_cast<uint16_t>(ds << 8 | 0x000F));
  f.LoadKp(kp);
  f.LoadKi(ki);
  f.LoadKd(kd);
  f.LoadIl(il);
  f.Update();
  return f;
}

TEST(Lm629Filter, Reset_AllZeroAndOutputZero) {
  Lm629Filter f;
  f.Reset();
  EXPECT_EQ(f.working(), Lm629Filter::Coefficients{});
  EXPECT_EQ(f.buffered(), Lm629Filter::Coefficients{});
  EXPECT_EQ(f.Step(1000, 0), 0);  // reset coefficients are 0: no drive even with error
  EXPECT_EQ(f.position_error(), 1000);
}

// AN-693's example kp = 000Ah: e = 100 -> u = 1000 -> PWM magnitude 1000 >> 8 = 3.
TEST(Lm629Filter, Proportional_An693Example_ExactOutput) {
  Lm629Filter f = MakeFilter(10, 0, 0, 0);
  EXPECT_EQ(f.Step(100, 0), 1000);
  EXPECT_EQ(PwmFromFilterOutput(f.output()), (Lm629MotorOutput{false, false, 3}));
}

TEST(Lm629Filter, Proportional_NegativeError_SymmetricMagnitude) {
  Lm629Filter f = MakeFilter(256, 0, 0, 0);
  EXPECT_EQ(f.Step(0, 5), -1280);
  EXPECT_EQ(PwmFromFilterOutput(f.output()), (Lm629MotorOutput{false, true, 5}));
  EXPECT_EQ(PwmFromFilterOutput(-255), (Lm629MotorOutput{false, true, 0}));  // dead zone
  EXPECT_EQ(PwmFromFilterOutput(255), (Lm629MotorOutput{false, false, 0}));
}

TEST(Lm629Filter, Error_SaturatesAt16Bits) {
  Lm629Filter f = MakeFilter(1, 0, 0, 0);
  EXPECT_EQ(f.Step(100000, 0), 32767);
  EXPECT_EQ(f.position_error(), 32767);
  EXPECT_EQ(f.Step(-100000, 0), -32768);
  EXPECT_EQ(f.position_error(), -32768);
  EXPECT_EQ(PwmFromFilterOutput(f.output()), (Lm629MotorOutput{false, true, 127}));
}

// UNCERTAIN choice: the sum saturates (40000 would wrap to -25536 and reverse the drive).
TEST(Lm629Filter, Sum_SaturatesInsteadOfWrapping) {
  Lm629Filter f = MakeFilter(100, 0, 0, 0);
  EXPECT_EQ(f.Step(400, 0), 32767);
  EXPECT_EQ(PwmFromFilterOutput(f.output()), (Lm629MotorOutput{false, false, 127}));
  EXPECT_EQ(f.Step(-400, 0), -32768);
}

// Constant e = 10, ki = 1000, il = 500: acc24 = 10·n; I = ki·(acc24 >> 8) is 0 up to
// n = 25 (250 >> 8 = 0), 1000 at n = 26 (260 >> 8 = 1) clamped to il = 500.
TEST(Lm629Filter, Integral_TopSixteenOfTwentyFourBits_ClampedByIl) {
  Lm629Filter f = MakeFilter(0, 1000, 0, 500);
  std::vector<int16_t> sums;
  for (int n = 1; n <= 26; ++n) {
    f.Step(10, 0);
    sums.push_back(f.integration_term());
  }
  EXPECT_EQ(sums[24], 0);    // n = 25
  EXPECT_EQ(sums[25], 500);  // n = 26
  EXPECT_EQ(f.accumulator(), 260);
  EXPECT_EQ(f.output(), 500);
}

TEST(Lm629Filter, Integral_BelowLimit_IsKiTimesTopBits) {
  Lm629Filter f = MakeFilter(0, 3, 0, 0x7FFF);
  for (int n = 0; n < 8; ++n) {
    f.Step(100, 0);  // acc24 = 800 -> 800 >> 8 = 3 -> I = 9
  }
  EXPECT_EQ(f.integration_term(), 9);
  f.Step(0, 1);  // acc24 = 799: still 3
  EXPECT_EQ(f.integration_term(), 9);
}

// Two's-complement top bits floor: a single −1 gives acc24 >> 8 = −1, so I = −ki (clamped).
TEST(Lm629Filter, Integral_NegativeFloors_ClampedToMinusIl) {
  Lm629Filter f = MakeFilter(0, 1000, 0, 400);
  f.Step(0, 1);
  EXPECT_EQ(f.accumulator(), -1);
  EXPECT_EQ(f.integration_term(), -400);
}

// e = 32767 every sample: after 257 samples 257·32767 = 8421119 > 2^23 − 1: saturated.
TEST(Lm629Filter, Accumulator_SaturatesAt24Bits) {
  Lm629Filter f = MakeFilter(0, 1, 0, 0x7FFF);
  for (int n = 0; n < 300; ++n) {
    f.Step(40000, 0);
  }
  EXPECT_EQ(f.accumulator(), 0x7FFFFF);
  EXPECT_EQ(f.integration_term(), 0x7FFF);
  for (int n = 0; n < 600; ++n) {  // 2^24 / 32768 = 512 samples from +max to -min
    f.Step(-40000, 0);
  }
  EXPECT_EQ(f.accumulator(), -0x800000);
  EXPECT_EQ(f.integration_term(), -0x7FFF);  // clamped by il = 7FFFh
}

// ds = 1 (every 2 samples), kd = 2, errors 0, 10, 30, 60, 100: D is taken at samples 0, 2,
// 4: 2·(0−0) = 0, 2·(30−0) = 60, 2·(100−30) = 140, and held in between.
TEST(Lm629Filter, Derivative_SampledEveryDsPlusOne_HeldBetween) {
  Lm629Filter f = MakeFilter(0, 0, 2, 0, /*ds=*/1);
  std::vector<int16_t> out;
  for (int32_t e : {0, 10, 30, 60, 100}) {
    out.push_back(f.Step(e, 0));
  }
  EXPECT_THAT(out, ElementsAre(0, 0, 60, 60, 140));
}

TEST(Lm629Filter, Derivative_DsZero_EverySample) {
  Lm629Filter f = MakeFilter(0, 0, 3, 0);
  std::vector<int16_t> out;
  for (int32_t e : {5, 7, 4}) {
    out.push_back(f.Step(e, 0));
  }
  EXPECT_THAT(out, ElementsAre(15, 6, -9));
}

// kp·e + ki·(acc >> 8) + kd·Δe, all at once: kp = 4, ki = 2, kd = 8, il = 100, e = 300:
// P = 1200, acc = 300 -> 1 -> I = 2, D = 8·300 = 2400: u = 3602.
TEST(Lm629Filter, Pid_SumOfTerms) {
  Lm629Filter f = MakeFilter(4, 2, 8, 100);
  EXPECT_EQ(f.Step(300, 0), 3602);
  EXPECT_EQ(f.integration_term(), 2);
  EXPECT_EQ(f.Step(300, 0), 1200 + 2 * 2 + 0);  // acc = 600 -> 2; Δe = 0
}

// LFIL only fills the buffers; UDF transfers at the next sample, and the update-pending
// signal (signals bit 13) is set from UDF until that sample has run.
TEST(Lm629Filter, DoubleBuffer_UdfTransfersAtNextSample) {
  Lm629Filter f = MakeFilter(10, 0, 0, 0);
  f.Step(1, 0);
  f.LoadControlWord(0x0008);
  f.LoadKp(20);
  EXPECT_EQ(f.Step(1, 0), 10);  // still the old kp
  EXPECT_EQ(f.buffered().kp, 20);
  EXPECT_FALSE(f.update_pending());
  f.Update();
  EXPECT_TRUE(f.update_pending());
  EXPECT_EQ(f.Step(1, 0), 20);
  EXPECT_FALSE(f.update_pending());
  EXPECT_EQ(f.working().kp, 20);
}

TEST(Lm629Filter, ControlWord_CarriesDs) {
  Lm629Filter f;
  f.LoadControlWord(0x0508);
  EXPECT_EQ(f.buffered().ds, 5);
}

TEST(Lm629Filter, ClearHistory_ZeroesIntegratorAndDerivative) {
  Lm629Filter f = MakeFilter(0, 100, 10, 1000);
  for (int n = 0; n < 10; ++n) {
    f.Step(100, 0);
  }
  ASSERT_NE(f.accumulator(), 0);
  f.ClearHistory();
  EXPECT_EQ(f.accumulator(), 0);
  EXPECT_EQ(f.integration_term(), 0);
  EXPECT_EQ(f.Step(0, 0), 0);
}

TEST(Lm629Filter, Pwm_MinusFullScale_ClampsTo127) {
  EXPECT_EQ(PwmFromFilterOutput(-32768), (Lm629MotorOutput{false, true, 127}));
  EXPECT_EQ(PwmFromFilterOutput(32767), (Lm629MotorOutput{false, false, 127}));
  EXPECT_EQ(PwmFromFilterOutput(256), (Lm629MotorOutput{false, false, 1}));
  EXPECT_EQ(PwmFromFilterOutput(0), (Lm629MotorOutput{false, false, 0}));
  EXPECT_DOUBLE_EQ((Lm629MotorOutput{false, true, 64}).Duty(), -0.5);
}

}  // namespace
}  // namespace tvs::sim
