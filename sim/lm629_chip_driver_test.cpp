// The real host driver (lm629::Lm629Driver) against the chip model: the two sides were
// written independently from the LM629 datasheet, so this checks that they agree.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "lm629/driver.h"
#include "protocol/result_matchers.h"
#include "sim/lm629_chip.h"

namespace tvs::sim {
namespace {

using ::tvs::testing::IsOk;
using ::tvs::testing::IsOkAndHolds;

// 1 µs per bus cycle, as an Arduino bit-banging the port takes: busy waits and the reset
// wait then end within the driver's poll limits.
Lm629Chip::Params ArduinoTimedParams() { return {.port_access_ns = 1'000}; }

TEST(Lm629ChipDriver, Reset_DriverResetCheckPasses) {
  Lm629Chip chip(ArduinoTimedParams());
  lm629::Lm629Driver driver(chip);
  ASSERT_THAT(driver.Reset(), IsOk());
  EXPECT_TRUE(driver.initialized());
  EXPECT_THAT(driver.ReadStatus(), IsOkAndHolds(lm629::StatusByte::Decode(0x80)));
}

TEST(Lm629ChipDriver, MoveTo_CompletesWithTrajectoryComplete) {
  Lm629Chip chip(ArduinoTimedParams());
  lm629::Lm629Driver driver(chip);
  ASSERT_THAT(driver.Reset(), IsOk());
  lm629::FilterParams filter;
  filter.kp = 256;
  ASSERT_THAT(driver.LoadAndUpdateFilter(filter), IsOk());
  ASSERT_THAT(driver.MoveTo(0x10000, 0x30000, 500, lm629::Reference::kAbsolute), IsOk());
  int32_t counts = 0;
  int samples = 0;
  while (!chip.trajectory().on_target() && samples < 1000) {
    chip.SetEncoder({counts, false, 0});
    chip.Step();
    counts += chip.output().SignedMagnitude();
    ++samples;
  }
  EXPECT_LT(samples, 1000);
  auto status = driver.ReadStatus();
  ASSERT_THAT(status, IsOk());
  EXPECT_TRUE(status->trajectory_complete);
  EXPECT_FALSE(status->motor_off);
  EXPECT_FALSE(status->command_error);
  EXPECT_THAT(driver.ReadDesiredPosition(), IsOkAndHolds(500));
  EXPECT_THAT(driver.ReadRealPosition(), IsOkAndHolds(500));
  EXPECT_THAT(driver.ReadDesiredVelocity(), IsOkAndHolds(0));
}

// A new acceleration during the move: the chip flags command error and the driver's STT
// check reports it.
TEST(Lm629ChipDriver, AccelerationChangeDuringMove_DriverSeesCommandError) {
  Lm629Chip chip(ArduinoTimedParams());
  lm629::Lm629Driver driver(chip);
  ASSERT_THAT(driver.Reset(), IsOk());
  ASSERT_THAT(driver.MoveTo(0x100, 0x30000, 100000, lm629::Reference::kAbsolute), IsOk());
  chip.Step();
  EXPECT_THAT(driver.MoveTo(0x200, 0x30000, 100000, lm629::Reference::kAbsolute),
              ::tvs::testing::IsError(lm629::Lm629Error::kCommandError));
}

}  // namespace
}  // namespace tvs::sim
