#include "protocol/canopen/sync.h"

#include <gtest/gtest.h>

#include <chrono>

#include "protocol/result_matchers.h"

namespace tvs::protocol::canopen {
namespace {

using std::chrono::milliseconds;
using ::tvs::testing::IsError;
using ::tvs::testing::IsOk;
using ::tvs::testing::IsOkAndHolds;

TimePoint At(int ms) { return TimePoint{} + milliseconds(ms); }
CanFrame Frame(const char* text) { return ParseCanFrame(text).value(); }

TEST(SyncCodec, Encode_WithAndWithoutCounter) {
  EXPECT_EQ(ToString(EncodeSync(0x80, std::nullopt)), "080#");
  EXPECT_EQ(ToString(EncodeSync(0x80, 1)), "080#01");
}

TEST(SyncConsumer, NoCounter_AcceptsDlc0RejectsDlc1) {
  SyncConsumer s;
  EXPECT_THAT(s.OnFrame(Frame("080#"), At(0)), IsOkAndHolds(SyncEvent{}));
  EXPECT_THAT(s.OnFrame(Frame("080#01"), At(0)), IsError(SyncError::kWrongLength));
  EXPECT_THAT(s.OnFrame(Frame("081#"), At(0)), IsError(SyncError::kNotSync));
}

TEST(SyncConsumer, Counter_ReturnsCounterAndRejectsDlc0) {
  SyncConsumer s;
  ASSERT_THAT(s.SetCounterOverflow(10), IsOk());
  EXPECT_THAT(s.OnFrame(Frame("080#03"), At(0)), IsOkAndHolds(SyncEvent{3}));
  EXPECT_THAT(s.OnFrame(Frame("080#0B"), At(0)), IsOkAndHolds(SyncEvent{}));
  EXPECT_THAT(s.OnFrame(Frame("080#"), At(0)), IsError(SyncError::kWrongLength));
}

TEST(SyncConsumer, CounterOverflow_ReservedValuesAndWhileCycleRefused) {
  SyncConsumer s;
  EXPECT_THAT(s.SetCounterOverflow(1), IsError(SdoAbort::kInvalidValue));
  EXPECT_THAT(s.SetCounterOverflow(241), IsError(SdoAbort::kInvalidValue));
  s.SetCyclePeriod(1000, At(0));
  EXPECT_THAT(s.SetCounterOverflow(2), IsError(SdoAbort::kDeviceState));
}

TEST(SyncConsumer, CobId_ProducerBitRefused) {
  SyncConsumer s;
  EXPECT_THAT(s.SetCobId(0x40000080), IsError(SdoAbort::kInvalidValue));
  EXPECT_THAT(s.SetCobId(0x00000081), IsOk());
  EXPECT_THAT(s.OnFrame(Frame("081#"), At(0)), IsOkAndHolds(SyncEvent{}));
}

TEST(SyncConsumer, CyclePeriod_TimeoutAfterOneAndAHalfCycles) {
  SyncConsumer s;
  s.SetCyclePeriod(10000, At(0));                 // 10 ms
  EXPECT_EQ(s.NextDeadline(), TimePoint::max());  // not before the first SYNC
  ASSERT_THAT(s.OnFrame(Frame("080#"), At(100)), IsOk());
  EXPECT_EQ(s.NextDeadline(), At(115));
  EXPECT_FALSE(s.Tick(At(114)));
  EXPECT_TRUE(s.Tick(At(115)));
  EXPECT_TRUE(s.timed_out());
  EXPECT_FALSE(s.Tick(At(200)));  // reported once
  ASSERT_THAT(s.OnFrame(Frame("080#"), At(200)), IsOk());
  EXPECT_FALSE(s.timed_out());
}

}  // namespace
}  // namespace tvs::protocol::canopen
