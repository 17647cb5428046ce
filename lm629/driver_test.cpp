#include "lm629/driver.h"

#include <gtest/gtest.h>

#include <vector>

#include "lm629/scripted_port.h"
#include "protocol/result_matchers.h"

namespace tvs::lm629 {
namespace {

using ::tvs::testing::IsError;
using ::tvs::testing::IsOk;
using ::tvs::testing::IsOkAndHolds;

using Script = std::vector<Lm629Transaction>;

// A busy poll that finds the chip ready (status 80h: motor off, busy clear).
Lm629Transaction Ready(uint8_t status = 0x80) { return ReadStatusReturns(status); }

// Busy poll, then command byte.
Script Command(uint8_t code) { return {Ready(), ExpectCommand(code)}; }
// Busy poll, then the word's two bytes high first: no poll between them.
Script WriteWord(uint8_t high, uint8_t low) { return {Ready(), ExpectData(high), ExpectData(low)}; }
Script ReadWord(uint8_t high, uint8_t low) {
  return {Ready(), ReadDataReturns(high), ReadDataReturns(low)};
}

Script Concat(std::initializer_list<Script> parts) {
  Script all;
  for (const Script& p : parts)
    all.insert(all.end(), p.begin(), p.end());
  return all;
}

// A clean reset: RESET, 84h, RSTI 0000h, 80h.
Script ResetScript() {
  return Concat({Command(0x00),
                 {ReadStatusReturns(0x00), ReadStatusReturns(0x84)},
                 Command(0x1D),
                 WriteWord(0x00, 0x00),
                 {ReadStatusReturns(0x81), ReadStatusReturns(0x80)},  // busy after the word
                 {ReadStatusReturns(0x80)}});
}

// Port + driver, already through a clean reset.
class DriverTest : public ::testing::Test {
 protected:
  void SetUp() override {
    port_.Expect(ResetScript());
    ASSERT_THAT(driver_.Reset(), IsOk());
  }
  void TearDown() override { port_.Finalize(); }

  ScriptedLm629Port port_;
  Lm629Driver driver_{port_};
};

TEST(Lm629DriverReset, Status84hThenRsti80h_Initialized) {
  ScriptedLm629Port port(ResetScript());
  Lm629Driver driver(port);
  EXPECT_FALSE(driver.initialized());
  EXPECT_THAT(driver.Reset(), IsOk());
  EXPECT_TRUE(driver.initialized());
  port.Finalize();
}

TEST(Lm629DriverReset, StatusC4hThenC0h_Accepted) {
  ScriptedLm629Port port(Concat({Command(0x00),
                                 {ReadStatusReturns(0xC4)},
                                 Command(0x1D),
                                 WriteWord(0x00, 0x00),
                                 {Ready(0xC0), ReadStatusReturns(0xC0)}}));
  Lm629Driver driver(port);
  EXPECT_THAT(driver.Reset(), IsOk());
  port.Finalize();
}

TEST(Lm629DriverReset, Never84h_RetriesResetThenSucceeds) {
  DriverConfig config;
  config.reset_poll_limit = 2;
  ScriptedLm629Port port(
      Concat({Command(0x00), {ReadStatusReturns(0x00), ReadStatusReturns(0x00)}, ResetScript()}));
  Lm629Driver driver(port, config);
  EXPECT_THAT(driver.Reset(), IsOk());
  EXPECT_TRUE(driver.initialized());
  port.Finalize();
}

TEST(Lm629DriverReset, After84hRstiLeaves84h_RetriesThenResetFailed) {
  DriverConfig config;
  config.reset_attempts = 2;
  const Script attempt = Concat({Command(0x00),
                                 {ReadStatusReturns(0x84)},
                                 Command(0x1D),
                                 WriteWord(0x00, 0x00),
                                 {Ready(0x84), ReadStatusReturns(0x84)}});
  ScriptedLm629Port port(Concat({attempt, attempt}));
  Lm629Driver driver(port, config);
  EXPECT_THAT(driver.Reset(), IsError(Lm629Error::kResetFailed));
  EXPECT_FALSE(driver.initialized());
  port.Finalize();
}

TEST(Lm629DriverReset, LinkError_ReturnedWithoutRetry) {
  ScriptedLm629Port port({Failing(TransactionKind::kReadStatus, Lm629Error::kLinkError)});
  Lm629Driver driver(port);
  EXPECT_THAT(driver.Reset(), IsError(Lm629Error::kLinkError));
  port.Finalize();
}

TEST(Lm629Driver, WriteBeforeReset_NotInitializedAndNothingSent) {
  ScriptedLm629Port port;
  Lm629Driver driver(port);
  EXPECT_THAT(driver.DefineHome(), IsError(Lm629Error::kNotInitialized));
  EXPECT_THAT(driver.MoveTo(1, 2, 3, Reference::kAbsolute), IsError(Lm629Error::kNotInitialized));
  port.Finalize();
}

TEST(Lm629Driver, ReadBeforeReset_Allowed) {
  ScriptedLm629Port port({ReadStatusReturns(0x84)});
  Lm629Driver driver(port);
  EXPECT_THAT(driver.ReadStatus(), IsOkAndHolds(StatusByte::Decode(0x84)));
  port.Finalize();
}

TEST_F(DriverTest, BusyPolls_RepeatUntilClearBeforeCommandAndEachWord) {
  port_.Expect({ReadStatusReturns(0x81),
                ReadStatusReturns(0x81),
                Ready(),
                ExpectCommand(0x1B),
                ReadStatusReturns(0x81),
                Ready(),
                ExpectData(0x01),
                ExpectData(0x00)});
  EXPECT_THAT(driver_.LoadPositionErrorThreshold(0x0100, OnPositionError::kInterruptOnly), IsOk());
}

TEST(Lm629Driver, BusyNeverClears_BusyTimeoutAndCommandNotWritten) {
  DriverConfig config;
  config.busy_poll_limit = 3;
  ScriptedLm629Port port(ResetScript());
  Lm629Driver driver(port, config);
  ASSERT_THAT(driver.Reset(), IsOk());
  port.Expect({ReadStatusReturns(0x81), ReadStatusReturns(0x81), ReadStatusReturns(0x81)});
  EXPECT_THAT(driver.DefineHome(), IsError(Lm629Error::kBusyTimeout));
  port.Finalize();
}

TEST_F(DriverTest, MaskInterrupts_Mski) {
  port_.Expect(Concat({Command(0x1C), WriteWord(0x00, 0x7E)}));
  EXPECT_THAT(driver_.MaskInterrupts(InterruptSet::All()), IsOk());
}

TEST_F(DriverTest, ResetInterrupts_TrajectoryCompleteOnly_Rsti007Ah) {
  port_.Expect(Concat({Command(0x1D), WriteWord(0x00, 0x7A)}));
  EXPECT_THAT(driver_.ResetInterrupts(InterruptSet{.trajectory_complete = true}), IsOk());
}

TEST_F(DriverTest, PositionError_LpesAndLpei) {
  port_.Expect(
      Concat({Command(0x1A), WriteWord(0x7F, 0xFF), Command(0x1B), WriteWord(0x00, 0x10)}));
  EXPECT_THAT(driver_.LoadPositionErrorThreshold(0x7FFF, OnPositionError::kStopMotor), IsOk());
  EXPECT_THAT(driver_.LoadPositionErrorThreshold(0x0010, OnPositionError::kInterruptOnly), IsOk());
  EXPECT_THAT(driver_.LoadPositionErrorThreshold(0x8000, OnPositionError::kStopMotor),
              IsError(Lm629Error::kOutOfRange));
}

TEST_F(DriverTest, LoadAndUpdateFilter_AllCoefficients_KpKiKdIlOrderThenUdf) {
  port_.Expect(Concat({Command(0x1E),
                       WriteWord(0x01, 0x0F),  // ds = 1, all four flagged
                       WriteWord(0x00, 0x0A),  // kp = 10
                       WriteWord(0x00, 0x02),  // ki = 2
                       WriteWord(0x01, 0x00),  // kd = 256
                       WriteWord(0x7F, 0xFF),  // il = 32767
                       Command(0x04)}));
  FilterParams f;
  f.derivative_sampling = 1;
  f.kp = 10;
  f.ki = 2;
  f.kd = 256;
  f.il = 0x7FFF;
  EXPECT_THAT(driver_.LoadAndUpdateFilter(f), IsOk());
}

// AN-693 filter module: LFIL 0008h, kp = 000Ah, then UDF.
TEST_F(DriverTest, LoadFilter_An693KpOnly_ThenUpdateFilter) {
  port_.Expect(
      Concat({Command(0x1E), WriteWord(0x00, 0x08), WriteWord(0x00, 0x0A), Command(0x04)}));
  FilterParams f;
  f.kp = 0x000A;
  EXPECT_THAT(driver_.LoadFilter(f), IsOk());
  EXPECT_THAT(driver_.UpdateFilter(), IsOk());
}

TEST_F(DriverTest, LoadFilter_CoefficientAbove7FFFh_OutOfRangeNothingSent) {
  FilterParams f;
  f.ki = 0x8000;
  EXPECT_THAT(driver_.LoadFilter(f), IsError(Lm629Error::kOutOfRange));
}

// Datasheet worked example (6 MHz words, datasheet user-units example).
TEST_F(DriverTest, MoveTo_Absolute_Ltrj002AhAccVelPosThenStt) {
  port_.Expect(Concat({Command(0x1F),
                       WriteWord(0x00, 0x2A),
                       WriteWord(0x00, 0x00),
                       WriteWord(0x00, 0x0F),  // A = 0000000Fh
                       WriteWord(0x00, 0x06),
                       WriteWord(0xD3, 0xA0),  // V = 0006D3A0h
                       WriteWord(0x00, 0x03),
                       WriteWord(0x0D, 0x40),  // P = 00030D40h
                       Command(0x01),
                       {Ready(0x00), ReadStatusReturns(0x00)}}));
  EXPECT_THAT(driver_.MoveTo(0x0000000F, 0x0006D3A0, 0x00030D40, Reference::kAbsolute), IsOk());
}

TEST_F(DriverTest, MoveTo_RelativeNegative_Ltrj002Bh) {
  port_.Expect(Concat({Command(0x1F),
                       WriteWord(0x00, 0x2B),
                       WriteWord(0x00, 0x00),
                       WriteWord(0x00, 0x09),
                       WriteWord(0x00, 0x05),
                       WriteWord(0x1E, 0xB8),
                       WriteWord(0xFF, 0xFF),
                       WriteWord(0xF0, 0x00),  // -4096 counts = one revolution back
                       Command(0x01),
                       {Ready(0x00), ReadStatusReturns(0x00)}}));
  EXPECT_THAT(driver_.MoveTo(9, 0x00051EB8, -4096, Reference::kRelative), IsOk());
}

TEST_F(DriverTest, RunVelocity_ForwardAndReverse) {
  const Script tail = Concat({WriteWord(0x00, 0x00),
                              WriteWord(0x0B, 0x74),
                              WriteWord(0x00, 0x11),
                              WriteWord(0x79, 0xED),
                              Command(0x01),
                              {Ready(0x00), ReadStatusReturns(0x00)}});
  port_.Expect(Concat({Command(0x1F), WriteWord(0x18, 0x28), tail}));
  port_.Expect(Concat({Command(0x1F), WriteWord(0x08, 0x28), tail}));
  EXPECT_THAT(driver_.RunVelocity(0x0B74, 0x001179ED, Direction::kForward), IsOk());
  EXPECT_THAT(driver_.RunVelocity(0x0B74, 0x001179ED, Direction::kReverse), IsOk());
}

TEST_F(DriverTest, Stop_SmoothAbruptMotorOff_StopWordThenStt) {
  for (uint8_t high : {0x04, 0x02, 0x01}) {
    port_.Expect(Concat({Command(0x1F),
                         WriteWord(high, 0x00),
                         Command(0x01),
                         {Ready(0x00), ReadStatusReturns(0x00)}}));
  }
  EXPECT_THAT(driver_.Stop(StopMode::kSmoothly), IsOk());
  EXPECT_THAT(driver_.Stop(StopMode::kAbruptly), IsOk());
  EXPECT_THAT(driver_.Stop(StopMode::kMotorOff), IsOk());
  EXPECT_THAT(driver_.Stop(StopMode::kNone), IsError(Lm629Error::kInvalidArgument));
}

TEST_F(DriverTest, StartMotion_ChipFlagsCommandError_CommandError) {
  port_.Expect(Concat({Command(0x01), {Ready(0x00), ReadStatusReturns(0x02)}}));
  EXPECT_THAT(driver_.StartMotion(), IsError(Lm629Error::kCommandError));
}

TEST_F(DriverTest, LoadTrajectory_PositionOnly_NoStt) {
  port_.Expect(
      Concat({Command(0x1F), WriteWord(0x00, 0x02), WriteWord(0x3F, 0xFF), WriteWord(0xFF, 0xFF)}));
  TrajectoryParams p;
  p.position = kMaxPositionCounts;
  EXPECT_THAT(driver_.LoadTrajectory(p), IsOk());
  p.position = kMaxPositionCounts + 1;  // 40000000h: outside +-2^30, nothing is sent
  EXPECT_THAT(driver_.LoadTrajectory(p), IsError(Lm629Error::kOutOfRange));
}

TEST_F(DriverTest, SetBreakpoint_AbsoluteAndRelative) {
  port_.Expect(Concat({Command(0x20),
                       WriteWord(0x00, 0x01),
                       WriteWord(0x00, 0x00),
                       Command(0x21),
                       WriteWord(0xFF, 0xFF),
                       WriteWord(0xFF, 0xFE)}));
  EXPECT_THAT(driver_.SetBreakpoint(0x00010000, Reference::kAbsolute), IsOk());
  EXPECT_THAT(driver_.SetBreakpoint(-2, Reference::kRelative), IsOk());
  EXPECT_THAT(driver_.SetBreakpoint(-0x40000001, Reference::kAbsolute),
              IsError(Lm629Error::kOutOfRange));
}

TEST_F(DriverTest, SimpleCommands_SipDfhPort8) {
  port_.Expect(Concat({Command(0x03), Command(0x02), Command(0x05)}));
  EXPECT_THAT(driver_.ArmIndexCapture(), IsOk());
  EXPECT_THAT(driver_.DefineHome(), IsOk());
  EXPECT_THAT(driver_.SelectOutputPort(OutputPort::k8Bit), IsOk());
  EXPECT_THAT(driver_.SelectOutputPort(OutputPort::k12Bit), IsError(Lm629Error::kInvalidArgument));
}

TEST(Lm629Driver, SelectOutputPort_Port12OnLm628_Sends06h) {
  DriverConfig config;
  config.chip = ChipVariant::kLm628;
  ScriptedLm629Port port(Concat({ResetScript(), Command(0x06)}));
  Lm629Driver driver(port, config);
  ASSERT_THAT(driver.Reset(), IsOk());
  EXPECT_THAT(driver.SelectOutputPort(OutputPort::k12Bit), IsOk());
  port.Finalize();
}

TEST_F(DriverTest, ReadStatus_NoBusyPoll) {
  port_.Expect({ReadStatusReturns(0x85)});
  const auto s = driver_.ReadStatus();
  ASSERT_THAT(s, IsOk());
  EXPECT_TRUE(s->busy);
  EXPECT_TRUE(s->trajectory_complete);
  EXPECT_TRUE(s->motor_off);
}

TEST_F(DriverTest, ReadSignals_Rdsigs) {
  port_.Expect(Concat({Command(0x0C), ReadWord(0x1C, 0x84)}));
  const auto s = driver_.ReadSignals();
  ASSERT_THAT(s, IsOk());
  EXPECT_TRUE(s->forward_direction);
  EXPECT_TRUE(s->velocity_mode);
  EXPECT_TRUE(s->on_target);
  EXPECT_TRUE(s->status.motor_off);
  EXPECT_TRUE(s->status.trajectory_complete);
  EXPECT_FALSE(s->host_interrupt);
  EXPECT_EQ(s->Encode(), 0x1C84);
}

TEST_F(DriverTest, ReadPositions_RdipRddpRdrp_HighWordFirstSigned) {
  port_.Expect(Concat({Command(0x09),
                       ReadWord(0x00, 0x00),
                       ReadWord(0x10, 0x00),
                       Command(0x08),
                       ReadWord(0x00, 0x03),
                       ReadWord(0x0D, 0x40),
                       Command(0x0A),
                       ReadWord(0xFF, 0xFF),
                       ReadWord(0xFF, 0xFF)}));
  EXPECT_THAT(driver_.ReadIndexPosition(), IsOkAndHolds(4096));
  EXPECT_THAT(driver_.ReadDesiredPosition(), IsOkAndHolds(200000));
  EXPECT_THAT(driver_.ReadRealPosition(), IsOkAndHolds(-1));
}

TEST_F(DriverTest, ReadVelocities_RddvRdrv_Signed) {
  port_.Expect(Concat({Command(0x07),
                       ReadWord(0xFF, 0xF9),
                       ReadWord(0x2C, 0x60),
                       Command(0x0B),
                       ReadWord(0xFF, 0xF9)}));
  EXPECT_THAT(driver_.ReadDesiredVelocity(), IsOkAndHolds(-0x0006D3A0));
  EXPECT_THAT(driver_.ReadRealVelocity(), IsOkAndHolds(-7));
}

TEST_F(DriverTest, ReadIntegrationSum_Rdsum) {
  port_.Expect(Concat({Command(0x0D), ReadWord(0x80, 0x00)}));
  EXPECT_THAT(driver_.ReadIntegrationSum(), IsOkAndHolds(-32768));
}

TEST_F(DriverTest, ReadLinkErrorMidWord_LinkError) {
  port_.Expect(Concat({Command(0x0A),
                       {Ready(),
                        ReadDataReturns(0x00),
                        Failing(TransactionKind::kReadData, Lm629Error::kLinkError)}}));
  EXPECT_THAT(driver_.ReadRealPosition(), IsError(Lm629Error::kLinkError));
}

TEST_F(DriverTest, Execute_RawBatch_ReturnsReplyBytes) {
  BusBatch b = MakeReadStatusBatch();
  b.Append(MakeReadBatch(Lm629Command::kReadRealVelocity));
  port_.Expect(Concat({{ReadStatusReturns(0x80)}, Command(0x0B), ReadWord(0x00, 0x05)}));
  const auto reply = driver_.Execute(b);
  ASSERT_THAT(reply, IsOk());
  EXPECT_EQ(std::vector<uint8_t>(reply->bytes().begin(), reply->bytes().end()),
            (std::vector<uint8_t>{0x80, 0x00, 0x05}));
}

}  // namespace
}  // namespace tvs::lm629
