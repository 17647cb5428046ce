#include "sim/axis.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <vector>

#include "lm629/driver.h"
#include "protocol/result_matchers.h"

namespace tvs::sim {
namespace {

using ::tvs::testing::IsOk;
using ::tvs::testing::IsOkAndHolds;

constexpr int64_t kSample_ns = 256'000;

TEST(SimAxis, Advance_TenSamplePeriods_RunsTenSamplesAndHooks) {
  SimAxis axis;
  std::vector<AxisSample> seen;
  axis.set_sample_hook([&](const AxisSample& s) { seen.push_back(s); });
  axis.Advance(10 * kSample_ns);
  EXPECT_EQ(axis.chip().samples(), 10);
  ASSERT_EQ(seen.size(), 10u);
  EXPECT_EQ(seen[0].sample_index, 1);
  EXPECT_EQ(seen[0].time_ns, 2 * kSample_ns);
  EXPECT_EQ(seen[9].time_ns, 11 * kSample_ns);
  EXPECT_EQ(axis.time_ns(), 10 * kSample_ns);
  EXPECT_TRUE(seen[9].motor_off);  // powered up in reset: motor off
}

TEST(SimAxis, Advance_OddChunks_CarriesRemainderExactly) {
  SimAxis axis;
  for (int k = 0; k < 1000; ++k) {
    axis.Advance(2'560);  // 1/100 sample
  }
  EXPECT_EQ(axis.chip().samples(), 10);
  EXPECT_EQ(axis.time_ns(), 10 * kSample_ns);
}

TEST(SimAxis, Port_BusyClearsAfterBusyTimeOfBusCycles) {
  SimAxis axis;             // 1 µs per bus cycle, 20 µs busy
  axis.Advance(2'000'000);  // past the power-up reset
  lm629::Lm629Port& port = axis.port();
  ASSERT_THAT(port.WriteCommand(lm629::Lm629Command::kDefineHome), IsOk());
  int busy_reads = 0;
  while (true) {
    const auto status = port.ReadStatus();
    ASSERT_THAT(status, IsOk());
    if ((*status & 0x01) == 0) {
      break;
    }
    ++busy_reads;
    ASSERT_LT(busy_reads, 1000);
  }
  EXPECT_EQ(busy_reads, 19);  // the 20th read, 20 µs after the command, sees busy clear
}

TEST(SimAxis, Driver_ResetOverAxisPort_PassesAndTimePasses) {
  SimAxis axis;
  lm629::Lm629Driver driver(axis.port());
  ASSERT_THAT(driver.Reset(), IsOk());
  // The chip powers up resetting (1 ms) and ignores the driver's RESET byte meanwhile; the
  // driver's 1 µs status polls wait the power-up reset out, then RSTI and its checks follow.
  EXPECT_GT(axis.time_ns(), 1'000'000);
  EXPECT_LT(axis.time_ns(), 1'100'000);
}

TEST(SimAxis, Driver_PositionMove_ReachesTargetExactlyAndRecordsStart) {
  SimAxis axis;
  lm629::Lm629Driver driver(axis.port());
  ASSERT_THAT(driver.Reset(), IsOk());
  lm629::FilterParams filter;
  filter.kp = 1000;
  filter.ki = 50;
  filter.kd = 0;
  filter.il = 2000;
  ASSERT_THAT(driver.LoadAndUpdateFilter(filter), IsOk());
  const int64_t before_start_ns = axis.time_ns();
  // 5 counts/sample, 0.05 counts/sample^2.
  ASSERT_THAT(driver.MoveTo(3277, 5 * 65536, 1024, lm629::Reference::kAbsolute), IsOk());
  EXPECT_GT(axis.last_start_command_ns(), before_start_ns);
  EXPECT_LE(axis.last_start_command_ns(), axis.time_ns());
  std::vector<int> pwm;
  axis.set_sample_hook([&](const AxisSample& s) { pwm.push_back(s.pwm_signed_magnitude); });
  axis.Advance(1'000'000'000);  // 1 s
  EXPECT_THAT(driver.ReadRealPosition(), IsOkAndHolds(1024));
  EXPECT_EQ(axis.plant().encoder_counts() - 0, 1024);
  ASSERT_EQ(pwm.size(), 3906u);                             // 1 s / 256 µs, rounded down
  EXPECT_GT(*std::max_element(pwm.begin(), pwm.end()), 0);  // it drove forward
  auto status = driver.ReadStatus();
  ASSERT_THAT(status, IsOk());
  EXPECT_TRUE(status->trajectory_complete);
}

TEST(SimAxis, StepSamples_SameAsAdvanceInWholeSamples) {
  SimAxis::Params params;
  SimAxis a(params);
  SimAxis b(params);
  lm629::Lm629Driver da(a.port());
  lm629::Lm629Driver db(b.port());
  ASSERT_THAT(da.Reset(), IsOk());
  ASSERT_THAT(db.Reset(), IsOk());
  lm629::FilterParams filter;
  filter.kp = 40;
  ASSERT_THAT(da.LoadAndUpdateFilter(filter), IsOk());
  ASSERT_THAT(db.LoadAndUpdateFilter(filter), IsOk());
  ASSERT_THAT(da.MoveTo(0x3FFFFFFF, 0x3FFFFFFF, 500, lm629::Reference::kAbsolute), IsOk());
  ASSERT_THAT(db.MoveTo(0x3FFFFFFF, 0x3FFFFFFF, 500, lm629::Reference::kAbsolute), IsOk());
  ASSERT_EQ(a.time_ns(), b.time_ns());
  a.StepSamples(400);
  for (int k = 0; k < 400; ++k) {
    b.Advance(b.sample_period_ns());
  }
  EXPECT_EQ(a.plant().angle_rad(), b.plant().angle_rad());
  EXPECT_EQ(a.chip().samples(), b.chip().samples());
  EXPECT_NE(a.plant().encoder_counts(), 0);
}

}  // namespace
}  // namespace tvs::sim
