#include "lm629/operations.h"

#include <gtest/gtest.h>

#include <set>
#include <string_view>
#include <vector>

#include "lm629/scripted_port.h"  // PrintTo(Lm629Error)
#include "protocol/result_matchers.h"

namespace tvs::lm629 {

void PrintTo(const BusOp& op, std::ostream* os) {
  *os << "{" << static_cast<int>(op.kind) << ", " << static_cast<int>(op.byte) << "}";
}

namespace {

using ::tvs::testing::IsError;
using ::tvs::testing::IsOk;
using ::tvs::testing::IsOkAndHolds;

constexpr BusOpKind kW = BusOpKind::kWaitNotBusy;
constexpr BusOpKind kC = BusOpKind::kWriteCommand;
constexpr BusOpKind kD = BusOpKind::kWriteData;
constexpr BusOpKind kR = BusOpKind::kReadData;
constexpr BusOpKind kS = BusOpKind::kReadStatus;

std::vector<BusOp> Ops(const BusBatch& b) { return {b.ops().begin(), b.ops().end()}; }

// The wire contract for the link: op kinds are fixed numbers.
TEST(BusOp, KindValues_AreTheLinkContract) {
  EXPECT_EQ(static_cast<int>(BusOpKind::kWaitNotBusy), 0);
  EXPECT_EQ(static_cast<int>(BusOpKind::kWriteCommand), 1);
  EXPECT_EQ(static_cast<int>(BusOpKind::kWriteData), 2);
  EXPECT_EQ(static_cast<int>(BusOpKind::kReadData), 3);
  EXPECT_EQ(static_cast<int>(BusOpKind::kReadStatus), 4);
  EXPECT_EQ(static_cast<int>(BusOpKind::kWaitReset), 5);
}

TEST(BusBatch, PushPastCapacity_ChecksAndAborts) {
  BusBatch b;
  for (size_t i = 0; i < kMaxBatchOps; ++i)
    b.Push(BusOpKind::kWaitNotBusy);
  EXPECT_EQ(b.size(), kMaxBatchOps);
  EXPECT_DEATH(b.Push(BusOpKind::kWaitNotBusy), "GW_CHECK failed");
}

TEST(Lm629Error, Describe_EveryErrorHasItsOwnText) {
  std::set<std::string_view> texts;
  for (Lm629Error e : {Lm629Error::kBusyTimeout,
                       Lm629Error::kCommandError,
                       Lm629Error::kOutOfRange,
                       Lm629Error::kResetFailed,
                       Lm629Error::kLinkError,
                       Lm629Error::kNotInitialized,
                       Lm629Error::kInvalidArgument,
                       Lm629Error::kProtocolError}) {
    EXPECT_TRUE(texts.insert(Describe(e)).second) << Describe(e);
  }
  EXPECT_EQ(Describe(Lm629Error::kBusyTimeout),
            "LM629 busy bit did not clear within the poll limit");
  EXPECT_EQ(Describe(static_cast<Lm629Error>(200)), "unknown LM629 error");
}

TEST(Operations, ResetBatch_ResetWaitRstiStatus) {
  const BusBatch b = MakeResetBatch();
  EXPECT_EQ(Ops(b),
            (std::vector<BusOp>{{kW, 0},
                                {kC, 0x00},
                                {BusOpKind::kWaitReset, 0},
                                {kW, 0},
                                {kC, 0x1D},
                                {kW, 0},
                                {kD, 0x00},
                                {kD, 0x00},
                                {kW, 0},
                                {kS, 0}}));
  EXPECT_EQ(b.reply_size(), 1u);
}

// Datasheet worked example at 6 MHz (datasheet user-units example) as one LTRJ + STT batch.
TEST(Operations, LoadAndStart_DatasheetExample_ExactOps) {
  TrajectoryParams p;
  p.acceleration = 0x0000000F;
  p.velocity = 0x0006D3A0;
  p.position = 0x00030D40;
  const auto b = MakeLoadAndStartBatch(p);
  ASSERT_THAT(b, IsOk());
  EXPECT_EQ(Ops(*b),
            (std::vector<BusOp>{{kW, 0},    {kC, 0x1F}, {kW, 0}, {kD, 0x00}, {kD, 0x2A}, {kW, 0},
                                {kD, 0x00}, {kD, 0x00}, {kW, 0}, {kD, 0x00}, {kD, 0x0F}, {kW, 0},
                                {kD, 0x00}, {kD, 0x06}, {kW, 0}, {kD, 0xD3}, {kD, 0xA0}, {kW, 0},
                                {kD, 0x00}, {kD, 0x03}, {kW, 0}, {kD, 0x0D}, {kD, 0x40}, {kW, 0},
                                {kC, 0x01}, {kW, 0},    {kS, 0}}));
  EXPECT_EQ(b->size(), 27u);  // the largest single operation (see kMaxBatchOps)
  EXPECT_EQ(b->reply_size(), 1u);
}

TEST(Operations, ReadBatch_Rdrp_TwoWordsEachPolled) {
  const BusBatch b = MakeReadBatch(Lm629Command::kReadRealPosition);
  EXPECT_EQ(Ops(b),
            (std::vector<BusOp>{
                {kW, 0}, {kC, 0x0A}, {kW, 0}, {kR, 0}, {kR, 0}, {kW, 0}, {kR, 0}, {kR, 0}}));
  EXPECT_EQ(b.reply_size(), 4u);
  EXPECT_EQ(MakeReadBatch(Lm629Command::kReadSignals).reply_size(), 2u);
}

TEST(Operations, TelemetryBatch_FitsCapacity) {
  BusBatch b = MakeReadStatusBatch();
  b.Append(MakeReadBatch(Lm629Command::kReadSignals));
  b.Append(MakeReadBatch(Lm629Command::kReadRealPosition));
  b.Append(MakeReadBatch(Lm629Command::kReadDesiredPosition));
  b.Append(MakeReadBatch(Lm629Command::kReadRealVelocity));
  EXPECT_EQ(b.size(), 27u);
  EXPECT_EQ(b.reply_size(), 13u);
  EXPECT_LE(b.size(), kMaxBatchOps);
}

TEST(Operations, Trajectory_RangeChecks) {
  TrajectoryParams p;
  p.velocity = kMaxVelocityWord + 1;
  EXPECT_THAT(MakeLoadTrajectoryBatch(p), IsError(Lm629Error::kOutOfRange));
  p = {};
  p.acceleration = kMaxAccelerationWord + 1;
  EXPECT_THAT(MakeLoadTrajectoryBatch(p), IsError(Lm629Error::kOutOfRange));
  p = {};
  p.position = 0x40000000;
  EXPECT_THAT(MakeLoadTrajectoryBatch(p), IsError(Lm629Error::kOutOfRange));
  p.position = kMinPositionCounts;
  EXPECT_THAT(MakeLoadTrajectoryBatch(p), IsOk());
  // Datasheet p20: the loaded acceleration must not exceed the loaded velocity.
  p = {};
  p.acceleration = 11;
  p.velocity = 10;
  EXPECT_THAT(MakeLoadTrajectoryBatch(p), IsError(Lm629Error::kOutOfRange));
  p.acceleration = 10;
  EXPECT_THAT(MakeLoadTrajectoryBatch(p), IsOk());
}

TEST(Operations, ControlWords_FromParams) {
  TrajectoryParams p;
  p.mode = TrajectoryMode::Velocity(Direction::kForward);
  p.acceleration = 1;
  p.velocity = 2;
  EXPECT_EQ(MakeTrajectoryControlWord(p).word(), 0x1828);
  FilterParams f;
  f.derivative_sampling = 2;
  f.kp = 10;
  f.il = 5;
  EXPECT_EQ(MakeFilterControlWord(f).word(), 0x0209);
}

TEST(Operations, Decoders_ShortReply_ProtocolError) {
  const std::vector<uint8_t> three = {1, 2, 3};
  EXPECT_THAT(DecodePositionReply(three), IsError(Lm629Error::kProtocolError));
  EXPECT_THAT(DecodeSignalsReply(three), IsError(Lm629Error::kProtocolError));
  EXPECT_THAT(DecodeStatusReply({}), IsError(Lm629Error::kProtocolError));
}

TEST(Operations, Decoders_HighByteFirstAndSigned) {
  const std::vector<uint8_t> minus_two = {0xFF, 0xFF, 0xFF, 0xFE};
  EXPECT_THAT(DecodePositionReply(minus_two), IsOkAndHolds(-2));
  const std::vector<uint8_t> velocity = {0x00, 0x06, 0xD3, 0xA0};
  EXPECT_THAT(DecodeDesiredVelocityReply(velocity), IsOkAndHolds(0x0006D3A0));
  const std::vector<uint8_t> rdrv = {0xC0, 0x00};  // RDRV minimum, C000h
  EXPECT_THAT(DecodeSignedWordReply(rdrv), IsOkAndHolds(-16384));
}

TEST(Operations, CheckResetReply_80hAndC0hPass) {
  for (uint8_t ok : {0x80, 0xC0}) {
    const std::vector<uint8_t> reply = {ok};
    EXPECT_THAT(CheckResetReply(reply), IsOk()) << int{ok};
  }
  for (uint8_t bad : {0x00, 0x84, 0x81, 0xC4, 0x82}) {
    const std::vector<uint8_t> reply = {bad};
    EXPECT_THAT(CheckResetReply(reply), IsError(Lm629Error::kResetFailed)) << int{bad};
  }
}

TEST(Operations, OutputPort_Port12OnLm629_InvalidArgument) {
  EXPECT_THAT(MakeOutputPortBatch(OutputPort::k12Bit, ChipVariant::kLm629),
              IsError(Lm629Error::kInvalidArgument));
  const auto b = MakeOutputPortBatch(OutputPort::k12Bit, ChipVariant::kLm628);
  ASSERT_THAT(b, IsOk());
  EXPECT_EQ(Ops(*b), (std::vector<BusOp>{{kW, 0}, {kC, 0x06}}));
}

}  // namespace
}  // namespace tvs::lm629
