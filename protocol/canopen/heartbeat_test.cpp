#include "protocol/canopen/heartbeat.h"

#include <gtest/gtest.h>

#include <chrono>

#include "protocol/result_matchers.h"

namespace tvs::protocol::canopen {
namespace {

using std::chrono::milliseconds;
using ::tvs::testing::IsError;
using ::tvs::testing::IsOk;

TimePoint At(int ms) { return TimePoint{} + milliseconds(ms); }

TEST(HeartbeatProducer, Period100ms_SendsEvery100ms) {
  HeartbeatProducer hb;
  hb.SetPeriod(100, At(0));
  EXPECT_EQ(hb.NextDeadline(), At(100));
  EXPECT_EQ(hb.Tick(At(99), 5, NmtState::kPreOperational), std::nullopt);
  auto f = hb.Tick(At(100), 5, NmtState::kPreOperational);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(ToString(*f), "705#7F");
  EXPECT_EQ(hb.NextDeadline(), At(200));
  // Late by 30 ms: the cadence stays on the 100 ms grid.
  f = hb.Tick(At(230), 5, NmtState::kOperational);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(ToString(*f), "705#05");
  EXPECT_EQ(hb.NextDeadline(), At(300));
}

TEST(HeartbeatProducer, PeriodZero_IsOff) {
  HeartbeatProducer hb;
  hb.SetPeriod(0, At(0));
  EXPECT_EQ(hb.NextDeadline(), TimePoint::max());
  EXPECT_EQ(hb.Tick(At(100000), 5, NmtState::kOperational), std::nullopt);
}

TEST(HeartbeatProducer, SendNow_SendsAtOnceAndRestartsPeriod) {
  HeartbeatProducer hb;
  hb.SetPeriod(100, At(0));
  hb.SendNow(At(40));
  auto f = hb.Tick(At(40), 5, NmtState::kStopped);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(ToString(*f), "705#04");
  EXPECT_EQ(hb.NextDeadline(), At(140));
}

TEST(HeartbeatConsumer, SetEntry_Layout_NodeIdAndTime) {
  HeartbeatConsumer hc;
  EXPECT_THAT(hc.SetEntry(1, 0x000301F4), IsOk());
  EXPECT_EQ(hc.entry(1), 0x000301F4u);
  EXPECT_THAT(hc.SetEntry(0, 0x000301F4), IsError(SdoAbort::kNoSubIndex));
  EXPECT_THAT(hc.SetEntry(3, 0x000301F4), IsError(SdoAbort::kNoSubIndex));
  EXPECT_THAT(hc.SetEntry(2, 0x010301F4), IsError(SdoAbort::kInvalidValue));
  EXPECT_THAT(hc.SetEntry(2, 0x00030064), IsError(SdoAbort::kParameterIncompatible));
  EXPECT_THAT(hc.SetEntry(2, 0x00030000), IsOk());  // time 0: unused, no conflict
}

TEST(HeartbeatConsumer, Timeout_AfterFirstHeartbeat_ReportsAndRearms) {
  HeartbeatConsumer hc;
  ASSERT_THAT(hc.SetEntry(1, 0x000301F4), IsOk());  // node 3, 500 ms
  std::vector<HeartbeatEvent> events;
  hc.Tick(At(10000), events);  // not armed before the first heartbeat
  EXPECT_TRUE(events.empty());
  EXPECT_EQ(hc.NextDeadline(), TimePoint::max());

  EXPECT_EQ(hc.OnMessage({3, NmtState::kOperational}, At(10000)),
            (HeartbeatEvent{1, 3, HeartbeatEventKind::kStarted, NmtState::kOperational}));
  EXPECT_EQ(hc.OnMessage({3, NmtState::kOperational}, At(10400)), std::nullopt);
  EXPECT_EQ(hc.NextDeadline(), At(10900));
  hc.Tick(At(10899), events);
  EXPECT_TRUE(events.empty());
  hc.Tick(At(10900), events);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0],
            (HeartbeatEvent{1, 3, HeartbeatEventKind::kTimeout, NmtState::kOperational}));
  EXPECT_TRUE(hc.AnyTimedOut());
  events.clear();
  hc.Tick(At(20000), events);  // reported once
  EXPECT_TRUE(events.empty());

  EXPECT_EQ(hc.OnMessage({3, NmtState::kPreOperational}, At(20000)),
            (HeartbeatEvent{1, 3, HeartbeatEventKind::kResumed, NmtState::kPreOperational}));
  EXPECT_FALSE(hc.AnyTimedOut());
  EXPECT_EQ(hc.NextDeadline(), At(20500));
}

TEST(HeartbeatConsumer, BootUpOfMonitoredNode_PausesMonitoring) {
  HeartbeatConsumer hc;
  ASSERT_THAT(hc.SetEntry(2, 0x00070064), IsOk());  // node 7, 100 ms
  (void)hc.OnMessage({7, NmtState::kOperational}, At(0));
  EXPECT_EQ(hc.OnMessage({7, NmtState::kInitialising}, At(50)),
            (HeartbeatEvent{2, 7, HeartbeatEventKind::kBootUp, NmtState::kInitialising}));
  std::vector<HeartbeatEvent> events;
  hc.Tick(At(1000), events);
  EXPECT_TRUE(events.empty());
  EXPECT_EQ(hc.OnMessage({7, NmtState::kPreOperational}, At(1000)),
            (HeartbeatEvent{2, 7, HeartbeatEventKind::kStarted, NmtState::kPreOperational}));
}

TEST(HeartbeatConsumer, OtherNodes_AreIgnored) {
  HeartbeatConsumer hc;
  ASSERT_THAT(hc.SetEntry(1, 0x000301F4), IsOk());
  EXPECT_EQ(hc.OnMessage({4, NmtState::kOperational}, At(0)), std::nullopt);
  EXPECT_EQ(hc.NextDeadline(), TimePoint::max());
}

}  // namespace
}  // namespace tvs::protocol::canopen
