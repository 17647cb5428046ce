#include "lm629/units.h"

#include <gtest/gtest.h>

#include <numbers>

#include "lm629/scripted_port.h"  // PrintTo(Lm629Error)
#include "protocol/result_matchers.h"

namespace tvs::lm629 {

namespace {

using ::tvs::testing::IsError;
using ::tvs::testing::IsOkAndHolds;

UnitConverter Make(uint32_t clock_hz, uint32_t counts_per_rev) {
  auto r = UnitConverter::Create(clock_hz, counts_per_rev);
  EXPECT_TRUE(r.has_value());
  return r.value();
}

TEST(UnitConverter, SamplePeriod_8MHzIs256us_6MHzIs341us) {
  EXPECT_DOUBLE_EQ(Make(kClock8MHz_Hz, 4096).sample_period_us(), 256.0);
  EXPECT_NEAR(Make(kClock6MHz_Hz, 4096).sample_period_us(), 341.333, 0.001);
}

TEST(UnitConverter, Create_BadClockOrResolution_InvalidArgument) {
  EXPECT_THAT(UnitConverter::Create(0, 4096), IsError(Lm629Error::kInvalidArgument));
  EXPECT_THAT(UnitConverter::Create(8'000'001, 4096), IsError(Lm629Error::kInvalidArgument));
  EXPECT_THAT(UnitConverter::Create(kClock8MHz_Hz, 0), IsError(Lm629Error::kInvalidArgument));
}

// Datasheet worked example (LM629 datasheet user units): 500-line encoder (R = 2000), 600 rpm,
// 1 rev/s^2, 100 revolutions. The 6 MHz words 0006D3A0h / 0000000Fh are the datasheet's.
TEST(UnitConverter, DatasheetExample_6MHz) {
  const UnitConverter u = Make(kClock6MHz_Hz, 2000);
  EXPECT_THAT(u.VelocityWordFromRpm(600.0), IsOkAndHolds(0x0006D3A0u));
  EXPECT_THAT(u.AccelerationWordFromRpmPerS(60.0), IsOkAndHolds(0x0000000Fu));
  EXPECT_THAT(u.PositionFromIncrements(100 * 2000), IsOkAndHolds(0x00030D40));
}

TEST(UnitConverter, DatasheetExample_8MHz) {
  const UnitConverter u = Make(kClock8MHz_Hz, 2000);
  EXPECT_THAT(u.VelocityWordFromRpm(600.0), IsOkAndHolds(0x00051EB8u));         // 335544.32
  EXPECT_THAT(u.AccelerationWordFromRpmPerS(60.0), IsOkAndHolds(0x00000009u));  // 8.59
}

// TVS axis: 1024 lines, 8 MHz. 1000 rpm = 1145324.61 -> 1145325 (rounded up);
// 10000 rpm/s = 2932.03 -> 2932 (rounded down).
TEST(UnitConverter, TvsAxis_RoundsToNearest) {
  const UnitConverter u = Make(kClock8MHz_Hz, kTvsCountsPerRev);
  EXPECT_THAT(u.VelocityWordFromRpm(1000.0), IsOkAndHolds(0x001179EDu));
  EXPECT_THAT(u.VelocityWordFromRpm(3000.0), IsOkAndHolds(0x00346DC6u));
  EXPECT_THAT(u.AccelerationWordFromRpmPerS(10000.0), IsOkAndHolds(0x00000B74u));
  EXPECT_THAT(u.AccelerationWordFromRpmPerS(100000.0), IsOkAndHolds(0x00007288u));
}

TEST(UnitConverter, Si_MatchesRpmPath) {
  const UnitConverter u = Make(kClock8MHz_Hz, kTvsCountsPerRev);
  EXPECT_THAT(u.VelocityWordFromRadPerS(100.0), IsOkAndHolds(1093704u));     // 1093704.44
  EXPECT_THAT(u.AccelerationWordFromRadPerS2(1000.0), IsOkAndHolds(2800u));  // 2799.88
  EXPECT_THAT(u.PositionFromRad(std::numbers::pi), IsOkAndHolds(2048));
  EXPECT_THAT(u.PositionFromRad(-std::numbers::pi / 2), IsOkAndHolds(-1024));
  // 1/8192 rev = half a count: ties round away from zero.
  EXPECT_THAT(u.PositionFromRad(2 * std::numbers::pi / 8192), IsOkAndHolds(1));
  EXPECT_THAT(u.PositionFromRad(-2 * std::numbers::pi / 8192), IsOkAndHolds(-1));
}

TEST(UnitConverter, Position_OutsidePlusMinus2To30_OutOfRange) {
  const UnitConverter u = Make(kClock8MHz_Hz, kTvsCountsPerRev);
  EXPECT_THAT(u.PositionFromIncrements(0x3FFFFFFF), IsOkAndHolds(0x3FFFFFFF));
  EXPECT_THAT(u.PositionFromIncrements(-0x40000000), IsOkAndHolds(-0x40000000));
  EXPECT_THAT(u.PositionFromIncrements(0x40000000), IsError(Lm629Error::kOutOfRange));
  EXPECT_THAT(u.PositionFromIncrements(-0x40000001), IsError(Lm629Error::kOutOfRange));
  // 2^30 counts = 262144 rev.
  EXPECT_THAT(u.PositionFromRad(262144.0 * 2 * std::numbers::pi), IsError(Lm629Error::kOutOfRange));
}

TEST(UnitConverter, Velocity_AboveMax_OutOfRangeNotWrapped) {
  const UnitConverter u = Make(kClock8MHz_Hz, kTvsCountsPerRev);
  // 3FFFFFFFh = 937499.999 rpm at 4096 counts/rev, 8 MHz.
  EXPECT_THAT(u.VelocityWordFromRpm(937499.999), IsOkAndHolds(kMaxVelocityWord));
  EXPECT_THAT(u.VelocityWordFromRpm(937500.0), IsError(Lm629Error::kOutOfRange));
  EXPECT_THAT(u.VelocityWordFromRpm(1e30), IsError(Lm629Error::kOutOfRange));
  EXPECT_THAT(u.VelocityWordFromRpm(-1.0), IsError(Lm629Error::kOutOfRange));
}

TEST(UnitConverter, Acceleration_NegativeOrTooSmall_OutOfRange) {
  const UnitConverter u = Make(kClock8MHz_Hz, kTvsCountsPerRev);
  EXPECT_THAT(u.AccelerationWordFromRpmPerS(-1.0), IsError(Lm629Error::kOutOfRange));
  // One LSB is 3.41 rpm/s: 1.7 rpm/s rounds to 0, which would stall the move.
  EXPECT_THAT(u.AccelerationWordFromRpmPerS(1.7), IsError(Lm629Error::kOutOfRange));
  EXPECT_THAT(u.AccelerationWordFromRpmPerS(1.8), IsOkAndHolds(1u));
  EXPECT_THAT(u.AccelerationWordFromRpmPerS(0.0), IsOkAndHolds(0u));
}

TEST(UnitConverter, VelocityCommand_SignSelectsDirection) {
  const UnitConverter u = Make(kClock8MHz_Hz, kTvsCountsPerRev);
  EXPECT_THAT(u.VelocityCommandFromRpm(-1000.0),
              IsOkAndHolds(VelocityCommand{Direction::kReverse, 0x001179EDu}));
  EXPECT_THAT(u.VelocityCommandFromRpm(1000.0),
              IsOkAndHolds(VelocityCommand{Direction::kForward, 0x001179EDu}));
  EXPECT_THAT(u.VelocityCommandFromRpm(-1e9), IsError(Lm629Error::kOutOfRange));
}

TEST(UnitConverter, ChipToUser_InvertsConversions) {
  const UnitConverter u = Make(kClock8MHz_Hz, kTvsCountsPerRev);
  // 1 count/sample at 8 MHz = 3906.25 counts/s = 57.22 rpm.
  EXPECT_DOUBLE_EQ(u.RpmFromRealVelocity(1), 57.220458984375);
  EXPECT_DOUBLE_EQ(u.RpmFromVelocityWord(0x00010000), 57.220458984375);
  EXPECT_DOUBLE_EQ(u.RpmFromVelocityWord(-0x00010000), -57.220458984375);
  EXPECT_NEAR(u.RpmPerSFromAccelerationWord(1), 3.410605131648481, 1e-12);
  EXPECT_DOUBLE_EQ(u.RadFromPosition(1024), std::numbers::pi / 2);
  EXPECT_DOUBLE_EQ(u.RadPerSFromRealVelocity(-1), -3906.25 / 4096 * 2 * std::numbers::pi);
  EXPECT_DOUBLE_EQ(u.RadPerSFromVelocityWord(0x00020000),
                   2 * 3906.25 / 4096 * 2 * std::numbers::pi);
  EXPECT_EQ(u.IncrementsFromPosition(-5), -5);
}

TEST(UnitConverter, PositionErrorThreshold_Max7FFFh) {
  const UnitConverter u = Make(kClock8MHz_Hz, kTvsCountsPerRev);
  EXPECT_THAT(u.PositionErrorThresholdFromIncrements(0x7FFF), IsOkAndHolds(0x7FFF));
  EXPECT_THAT(u.PositionErrorThresholdFromIncrements(0x8000), IsError(Lm629Error::kOutOfRange));
}

// Derivative interval = (ds + 1) x T: 256 us -> 0, 65536 us -> FFh at 8 MHz.
TEST(UnitConverter, DerivativeSampling_FromUs) {
  const UnitConverter u = Make(kClock8MHz_Hz, kTvsCountsPerRev);
  EXPECT_THAT(u.DerivativeSamplingFromUs(256.0), IsOkAndHolds(0));
  EXPECT_THAT(u.DerivativeSamplingFromUs(1024.0), IsOkAndHolds(3));
  EXPECT_THAT(u.DerivativeSamplingFromUs(65536.0), IsOkAndHolds(255));
  EXPECT_THAT(u.DerivativeSamplingFromUs(65536.0 + 256.0), IsError(Lm629Error::kOutOfRange));
  EXPECT_THAT(u.DerivativeSamplingFromUs(100.0), IsError(Lm629Error::kOutOfRange));
  EXPECT_DOUBLE_EQ(u.DerivativeIntervalUs(255), 65536.0);
}

}  // namespace
}  // namespace tvs::lm629
