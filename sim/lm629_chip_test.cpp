#include "sim/lm629_chip.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <vector>

#include "lm629/commands.h"
#include "protocol/result_matchers.h"

namespace tvs::sim {
namespace {

using lm629::Lm629Command;
using ::testing::ElementsAre;

constexpr int64_t kSampleNs = 256'000;  // 2048 clocks at 8 MHz
constexpr int64_t kResetNs = 1'000'000;
constexpr int64_t kBusyNs = 20'000;

// A host on the chip's byte-level port, written like every driver surveyed
// (datasheet busy bit): busy check before each command and each word, word = high
// byte then low byte with no poll in between. Polling costs 1 µs of chip time per read.
class Host {
 public:
  explicit Host(Lm629Chip& chip) : chip_(chip), port_(chip) {}

  uint8_t Status() { return port_.ReadStatus().value(); }
  void WaitNotBusy() {
    for (int i = 0; i < 1000 && (Status() & lm629::kStatusBusy) != 0; ++i) {
      chip_.Advance(1'000);
    }
    ASSERT_EQ(Status() & lm629::kStatusBusy, 0);
  }
  void Command(Lm629Command c) {
    WaitNotBusy();
    ASSERT_TRUE(port_.WriteCommand(c).has_value());
  }
  void Word(uint16_t w) {
    WaitNotBusy();
    ASSERT_TRUE(port_.WriteData(static_cast<uint8_t>(w >> 8)).has_value());
    ASSERT_TRUE(port_.WriteData(static_cast<uint8_t>(w & 0xFF)).has_value());
  }
  void Long(uint32_t v) {
    Word(static_cast<uint16_t>(v >> 16));
    Word(static_cast<uint16_t>(v & 0xFFFF));
  }
  uint16_t ReadWord() {
    WaitNotBusy();
    const uint8_t hi = port_.ReadData().value();
    const uint8_t lo = port_.ReadData().value();
    return static_cast<uint16_t>(hi << 8 | lo);
  }
  uint32_t ReadLong() {
    const uint32_t hi = ReadWord();
    return hi << 16 | ReadWord();
  }
  uint16_t Read16(Lm629Command c) {
    Command(c);
    return ReadWord();
  }
  uint32_t Read32(Lm629Command c) {
    Command(c);
    return ReadLong();
  }
  void Rsti(uint16_t keep = 0x0000) {
    Command(Lm629Command::kResetInterrupts);
    Word(keep);
  }
  // Datasheet reset check: 84h within 1.5 ms, RSTI 0000h, then 80h.
  void ResetCheck() {
    chip_.Advance(1'500'000);
    ASSERT_EQ(Status(), 0x84);
    Rsti();
    WaitNotBusy();
    ASSERT_EQ(Status(), 0x80);
  }
  void LoadKp(uint16_t kp) {
    Command(Lm629Command::kLoadFilter);
    Word(0x0008);
    Word(kp);
    Command(Lm629Command::kUpdateFilter);
  }
  void Move(uint32_t a, uint32_t v, int32_t p) {
    Command(Lm629Command::kLoadTrajectory);
    Word(0x002A);
    Long(a);
    Long(v);
    Long(static_cast<uint32_t>(p));
    Command(Lm629Command::kStartMotion);
  }
  /// Runs the chip up to the next sample boundary, so the host traffic that follows (at
  /// most ~200 µs of busy waits in these tests) lands before the next sample.
  void SyncToSample() { chip_.Step(); }
  lm629::Lm629Port& port() { return port_; }

 private:
  Lm629Chip& chip_;
  lm629::Lm629Port& port_;
};

// The in-test plant: a motor whose encoder advances by the signed PWM magnitude each
// sample (counts/sample = duty · 128). With kp = 256 (one PWM step per count of error) the
// real position catches up with the desired one in one sample.
struct IntegratorPlant {
  int32_t counts = 0;
  bool stalled = false;
  void Sample(Lm629Chip& chip) {
    chip.SetEncoder({counts, false, 0});
    chip.Step();
    if (!stalled)
      counts += chip.output().SignedMagnitude();
  }
};

TEST(Lm629Chip, PowerUp_StatusZeroDuringReset_Then84) {
  Lm629Chip chip;
  Host host(chip);
  EXPECT_EQ(host.Status(), 0x00);
  chip.Advance(kResetNs - 125);  // one clock short
  EXPECT_EQ(host.Status(), 0x00);
  EXPECT_TRUE(chip.resetting());
  chip.Advance(125);
  EXPECT_EQ(host.Status(), 0x84);  // motor off + trajectory complete
}

TEST(Lm629Chip, ResetCheck_RstiGives80) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  EXPECT_FALSE(chip.host_interrupt());
}

TEST(Lm629Chip, ResetCommand_TakesResetTime_ThenBackTo84) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.Command(Lm629Command::kReset);
  EXPECT_EQ(host.Status(), 0x00);
  chip.Advance(kResetNs - 125);
  EXPECT_EQ(host.Status(), 0x00);
  chip.Advance(125);
  EXPECT_EQ(host.Status(), 0x84);
}

TEST(Lm629Chip, HardwareReset_WhileMoving_StopsAndRehomes) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.LoadKp(256);
  IntegratorPlant plant;
  host.Move(0x10000, 0x30000, 1000);
  for (int i = 0; i < 20; ++i)
    plant.Sample(chip);
  ASSERT_GT(plant.counts, 0);
  chip.SetEncoder({plant.counts, false, 0});
  chip.HardwareReset();
  EXPECT_EQ(host.Status(), 0x00);
  chip.Advance(kResetNs);
  EXPECT_EQ(host.Status(), 0x84);
  EXPECT_EQ(host.Read32(Lm629Command::kReadRealPosition), 0u);  // home = reset position
  EXPECT_EQ(chip.output(), Lm629MotorOutput{});
}

// Busy is held busy_ns = 20 µs = 160 clocks after a command byte and after each word.
TEST(Lm629Chip, Busy_HeldForBusyTimeAfterCommandAndEachWord) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  ASSERT_TRUE(host.port().WriteCommand(Lm629Command::kMaskInterrupts).has_value());
  EXPECT_EQ(host.Status(), 0x81);
  chip.Advance(kBusyNs - 125);
  EXPECT_EQ(host.Status(), 0x81);
  chip.Advance(125);
  EXPECT_EQ(host.Status(), 0x80);
  ASSERT_TRUE(host.port().WriteData(0x00).has_value());
  EXPECT_EQ(host.Status(), 0x80);  // no busy between the two bytes of a word
  ASSERT_TRUE(host.port().WriteData(0x04).has_value());
  EXPECT_EQ(host.Status(), 0x81);
  chip.Advance(kBusyNs);
  EXPECT_EQ(host.Status(), 0x80);
}

// Writes while busy are ignored (datasheet p22): the bytes written during busy do not count
// toward the MSKI word, so the next two bytes form it and no command error is raised.
TEST(Lm629Chip, WriteWhileBusy_Ignored) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  auto& port = host.port();
  ASSERT_TRUE(port.WriteCommand(Lm629Command::kMaskInterrupts).has_value());
  ASSERT_TRUE(port.WriteData(0x00).has_value());  // busy: ignored
  ASSERT_TRUE(port.WriteData(0x00).has_value());  // busy: ignored
  host.Word(0x0002);                              // MSKI: command error only
  host.WaitNotBusy();
  EXPECT_EQ(host.Status(), 0x80);
  // A command byte while busy is ignored too: this RDSIGS never happens.
  host.Command(Lm629Command::kReadSignals);
  ASSERT_TRUE(port.WriteCommand(Lm629Command::kDefineHome).has_value());
  EXPECT_EQ(host.ReadWord(), 0x0580);
  // Now provoke a command error and check that the mask took: HI follows bit 1 only.
  host.WaitNotBusy();
  ASSERT_TRUE(port.WriteData(0x12).has_value());  // no write expected
  EXPECT_EQ(host.Status(), 0x82);
  EXPECT_TRUE(chip.host_interrupt());
}

// Reads while busy return the stale I/O buffer and do not advance the transfer.
TEST(Lm629Chip, ReadWhileBusy_ReturnsStaleByteWithoutError) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals), 0x0580);  // io buffer now 80h
  host.WaitNotBusy();
  ASSERT_TRUE(host.port().WriteCommand(Lm629Command::kReadSignals).has_value());
  EXPECT_THAT(host.port().ReadData(), testing::IsOkAndHolds(0x80));  // stale, busy
  EXPECT_EQ(host.ReadWord(), 0x0580);
  EXPECT_EQ(host.Status(), 0x81);  // busy after the word, no command error
}

TEST(Lm629Chip, ReadWhereWriteExpected_CommandError) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.Command(Lm629Command::kLoadTrajectory);
  host.WaitNotBusy();
  EXPECT_THAT(host.port().ReadData(), testing::IsOkAndHolds(0x00));  // stale
  EXPECT_EQ(host.Status(), 0x82);
  // The LTRJ was abandoned: a following data word is an error too (still 82h after RSTI
  // clears and the stray word sets it again).
  host.Rsti();
  host.Word(0x002A);
  host.WaitNotBusy();
  EXPECT_EQ(host.Status(), 0x82);
}

TEST(Lm629Chip, WriteWhereReadExpected_CommandError) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.Command(Lm629Command::kReadRealPosition);
  host.Word(0x1234);
  host.WaitNotBusy();
  EXPECT_EQ(host.Status(), 0x82);
}

TEST(Lm629Chip, TooManyWords_CommandError) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.Command(Lm629Command::kReadRealVelocity);
  EXPECT_EQ(host.ReadWord(), 0x0000);
  EXPECT_EQ(host.Status() & 0xFE, 0x80);
  host.ReadWord();  // RDRV has one word only
  EXPECT_EQ(host.Status() & 0xFE, 0x82);
}

// A new command byte abandons an unfinished transfer without a command error.
TEST(Lm629Chip, CommandDuringTransfer_AbandonsWithoutError) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.Command(Lm629Command::kLoadTrajectory);
  host.Word(0x002A);
  host.Word(0x0000);  // acceleration high word; the rest never comes
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals), 0x0580);
  EXPECT_EQ(host.Status() & 0xFE, 0x80);
}

// Read data is latched when the read command is written, so both words of a 32-bit read
// belong to one instant even if a sample runs between them.
TEST(Lm629Chip, ReadData_LatchedAtCommand) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  chip.SetEncoder({0x12345, false, 0});
  host.Command(Lm629Command::kReadRealPosition);
  chip.SetEncoder({0x23456, false, 0});
  chip.Step();
  EXPECT_EQ(host.ReadLong(), 0x12345u);
  EXPECT_EQ(host.Read32(Lm629Command::kReadRealPosition), 0x23456u);
}

// Signals bits 11 (velocity mode) and 12 (forward) follow the LTRJ word before STT.
TEST(Lm629Chip, Signals_ModeBitsFollowLtrjBeforeStt) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.Command(Lm629Command::kLoadTrajectory);
  host.Word(0x1800);
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals), 0x1D80);
}

TEST(Lm629Chip, UndefinedCommand_CommandError) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  ASSERT_TRUE(host.port().WriteCommand(uint8_t{0x0F}).has_value());
  EXPECT_EQ(host.Status(), 0x83);  // busy + command error + motor off
}

// After reset: 8-bit mode, on target, motor off + trajectory complete copies, and HI (bit 15)
// because the trajectory-complete interrupt is enabled by reset.
TEST(Lm629Chip, Signals_AfterReset_Exact) {
  Lm629Chip chip;
  Host host(chip);
  chip.Advance(kResetNs);
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals), 0x8584);
  EXPECT_TRUE(chip.host_interrupt());
  host.Rsti();
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals), 0x0580);
}

TEST(Lm629Chip, LfilUdf_DoubleBuffered_SignalBit13UntilNextSample) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.Command(Lm629Command::kLoadFilter);
  host.Word(0x030F);  // ds = 3, all four coefficients
  host.Word(10);
  host.Word(20);
  host.Word(30);
  host.Word(40);
  EXPECT_EQ(chip.filter().buffered(), (Lm629Filter::Coefficients{10, 20, 30, 40, 3}));
  EXPECT_EQ(chip.filter().working(), Lm629Filter::Coefficients{});
  host.Command(Lm629Command::kUpdateFilter);
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals), 0x2580);
  chip.Step();
  EXPECT_EQ(chip.filter().working(), (Lm629Filter::Coefficients{10, 20, 30, 40, 3}));
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals), 0x0580);
  EXPECT_EQ(host.Status() & 0xFE, 0x80);
}

// The whole loop: kp = 256 and the integrator plant. Desired positions 1, 3, 6, 8, 9 (see
// Lm629Trajectory tests); the real position follows one sample later; the sample after the
// landing completes the trajectory.
TEST(Lm629Chip, PositionMove_ClosedLoop_CompletesOnTarget) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.LoadKp(256);
  host.SyncToSample();
  host.Move(0x00010000, 0x00030000, 9);
  host.WaitNotBusy();
  EXPECT_EQ(host.Status(), 0x00);  // motor on, trajectory running
  IntegratorPlant plant;
  std::vector<int32_t> desired, real;
  for (int i = 0; i < 7; ++i) {
    plant.Sample(chip);
    desired.push_back(chip.desired_position());
    real.push_back(plant.counts);
  }
  EXPECT_THAT(desired, ElementsAre(1, 3, 6, 8, 9, 9, 9));
  EXPECT_THAT(real, ElementsAre(1, 3, 6, 8, 9, 9, 9));
  EXPECT_EQ(host.Status(), 0x04);  // trajectory complete, motor on
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredPosition), 9u);
  EXPECT_EQ(host.Read32(Lm629Command::kReadRealPosition), 9u);
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredVelocity), 0u);
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals), 0x8504);  // HI, on target, 8-bit, bit 2
  EXPECT_EQ(chip.output(), (Lm629MotorOutput{false, false, 0}));
}

// The trajectory-complete flag must not be set before the move ends.
TEST(Lm629Chip, PositionMove_FlagSetExactlyAtCompletionSample) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.LoadKp(256);
  host.SyncToSample();
  host.Move(0x00010000, 0x00030000, 9);
  IntegratorPlant plant;
  std::vector<bool> complete;
  for (int i = 0; i < 6; ++i) {
    plant.Sample(chip);
    complete.push_back((chip.ReadStatusByte() & lm629::kStatusTrajectoryComplete) != 0);
  }
  EXPECT_THAT(complete, ElementsAre(false, false, false, false, false, true));
}

// Velocity mode forward, a = 0.5, v = 1: RDDV reads 8000h then 10000h; RDRV reads whole
// counts/sample from the encoder; a smooth stop (0400h + STT) completes.
TEST(Lm629Chip, VelocityMode_ReadsAndSmoothStop) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.LoadKp(256);
  host.SyncToSample();
  host.Command(Lm629Command::kLoadTrajectory);
  host.Word(0x1828);
  host.Long(0x8000);
  host.Long(0x10000);
  host.Command(Lm629Command::kStartMotion);
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals) & 0x1C00, 0x1800);  // fwd, velocity
  IntegratorPlant plant;
  plant.Sample(chip);
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredVelocity), 0x8000u);
  for (int i = 0; i < 9; ++i)
    plant.Sample(chip);
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredVelocity), 0x10000u);
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredPosition), 9u);  // 0.5 + 1.5 + ... 9.5
  EXPECT_EQ(host.Read16(Lm629Command::kReadRealVelocity), 1u);
  plant.Sample(chip);
  host.Command(Lm629Command::kLoadTrajectory);
  host.Word(0x0400);
  host.Command(Lm629Command::kStartMotion);
  plant.Sample(chip);
  plant.Sample(chip);
  EXPECT_EQ(host.Status() & 0xFE, 0x04);
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredVelocity), 0u);
}

TEST(Lm629Chip, VelocityModeReverse_RddvNegative) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.SyncToSample();
  host.Command(Lm629Command::kLoadTrajectory);
  host.Word(0x0828);
  host.Long(0x8000);
  host.Long(0x10000);
  host.Command(Lm629Command::kStartMotion);
  IntegratorPlant plant;
  plant.Sample(chip);
  plant.Sample(chip);
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredVelocity), 0xFFFF0000u);
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredPosition), 0xFFFFFFFEu);  // floor(-1.5)
}

TEST(Lm629Chip, SttWithNewAccelerationDuringMove_CommandErrorAndIgnored) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.LoadKp(256);
  host.Move(0x10000, 0x30000, 1000);
  IntegratorPlant plant;
  plant.Sample(chip);
  host.Command(Lm629Command::kLoadTrajectory);
  host.Word(0x0020);
  host.Long(0x20000);
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals) & 0x4000, 0x4000);
  host.Command(Lm629Command::kStartMotion);
  host.WaitNotBusy();
  EXPECT_EQ(host.Status(), 0x02);
  EXPECT_EQ(chip.trajectory().acceleration(), 0x10000u);
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals) & 0x4000, 0x4000);  // still loaded
}

TEST(Lm629Chip, VelocityChangeOnTheFly_Accepted) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.LoadKp(256);
  host.Move(0x10000, 0x30000, 1000);
  IntegratorPlant plant;
  for (int i = 0; i < 5; ++i)
    plant.Sample(chip);
  host.Command(Lm629Command::kLoadTrajectory);
  host.Word(0x0008);
  host.Long(0x50000);
  host.Command(Lm629Command::kStartMotion);
  for (int i = 0; i < 5; ++i)
    plant.Sample(chip);
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredVelocity), 0x50000u);
  EXPECT_EQ(host.Status() & 0xFE, 0x00);
}

// LPES: a stalled motor lets the error grow past the threshold: flag, motor off, and the
// trajectory-complete flag (motor off) in the same sample.
TEST(Lm629Chip, Lpes_StalledMotor_TurnsMotorOff) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.LoadKp(256);
  host.Command(Lm629Command::kLoadPositionErrorForStop);
  host.Word(5);
  host.SyncToSample();
  host.Move(0x10000, 0x30000, 1000);
  IntegratorPlant plant;
  plant.stalled = true;
  // Desired 1, 3, 6: the error 6 > 5 trips at the third sample.
  plant.Sample(chip);
  plant.Sample(chip);
  EXPECT_EQ(host.Status(), 0x00);
  plant.Sample(chip);
  EXPECT_EQ(host.Status(), 0xA4);
  EXPECT_EQ(chip.output(), Lm629MotorOutput{});
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals) & 0x0200, 0x0200);
  // Motor off: desired follows real, so no error accumulates; STT turns it back on.
  plant.Sample(chip);
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredPosition), 0u);
  host.Rsti();
  host.Command(Lm629Command::kLoadTrajectory);
  host.Word(0x0000);
  host.Command(Lm629Command::kStartMotion);
  host.WaitNotBusy();
  EXPECT_EQ(host.Status(), 0x00);
}

TEST(Lm629Chip, Lpei_FlagOnlyMotorStaysOn) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.LoadKp(256);
  host.Command(Lm629Command::kLoadPositionErrorForInterrupt);
  host.Word(5);
  host.SyncToSample();
  host.Move(0x10000, 0x30000, 1000);
  IntegratorPlant plant;
  plant.stalled = true;
  for (int i = 0; i < 3; ++i)
    plant.Sample(chip);
  EXPECT_EQ(host.Status(), 0x20);
  EXPECT_EQ(chip.output(), (Lm629MotorOutput{false, false, 6}));
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals) & 0x0200, 0x0000);
}

TEST(Lm629Chip, MotorOffStop_LtrjBit8_ThenSttTurnsOn) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.LoadKp(256);
  host.Move(0x10000, 0x30000, 1000);
  IntegratorPlant plant;
  for (int i = 0; i < 3; ++i)
    plant.Sample(chip);
  host.Command(Lm629Command::kLoadTrajectory);
  host.Word(0x0100);
  host.Command(Lm629Command::kStartMotion);
  host.WaitNotBusy();
  EXPECT_EQ(host.Status(), 0x84);
  plant.Sample(chip);
  EXPECT_EQ(chip.output(), Lm629MotorOutput{});
  EXPECT_EQ(host.Read16(Lm629Command::kReadIntegrationSum), 0u);
}

// SBPA with the breakpoint interrupt unmasked: desired 1, 3, 6 crosses 5 at sample 3.
TEST(Lm629Chip, BreakpointAbsolute_FiresWhenDesiredCrosses) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.Command(Lm629Command::kMaskInterrupts);
  host.Word(0x0040);
  host.Command(Lm629Command::kSetBreakpointAbsolute);
  host.Long(5);
  host.LoadKp(256);
  host.SyncToSample();
  host.Move(0x10000, 0x30000, 9);
  IntegratorPlant plant;
  plant.Sample(chip);
  plant.Sample(chip);
  EXPECT_EQ(host.Status(), 0x00);
  EXPECT_FALSE(chip.host_interrupt());
  plant.Sample(chip);
  EXPECT_EQ(host.Status(), 0x40);
  EXPECT_TRUE(chip.host_interrupt());
  host.Rsti();
  for (int i = 0; i < 3; ++i)
    plant.Sample(chip);  // one-shot: no second breakpoint
  EXPECT_EQ(host.Status(), 0x04);
  EXPECT_FALSE(chip.host_interrupt());  // trajectory complete is masked by MSKI 0040h
}

// Reset masks only the breakpoint interrupt (datasheet p14): the flag is set, HI stays low;
// trajectory complete (enabled by reset) raises HI.
TEST(Lm629Chip, Reset_MasksOnlyBreakpointInterrupt) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.Command(Lm629Command::kSetBreakpointAbsolute);
  host.Long(2);
  host.LoadKp(256);
  host.SyncToSample();
  host.Move(0x10000, 0x10000, 3);
  IntegratorPlant plant;
  plant.Sample(chip);
  plant.Sample(chip);  // desired 2
  EXPECT_EQ(host.Status(), 0x40);
  EXPECT_FALSE(chip.host_interrupt());
  for (int i = 0; i < 3; ++i)
    plant.Sample(chip);
  EXPECT_EQ(host.Status(), 0x44);
  EXPECT_TRUE(chip.host_interrupt());
}

TEST(Lm629Chip, BreakpointRelative_AddsToTarget) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.LoadKp(256);
  host.SyncToSample();
  host.Move(0x10000, 0x30000, 9);
  host.Command(Lm629Command::kSetBreakpointRelative);
  host.Long(static_cast<uint32_t>(-3));  // 9 - 3 = 6
  IntegratorPlant plant;
  plant.Sample(chip);
  plant.Sample(chip);
  EXPECT_EQ(host.Status() & 0x40, 0x00);
  plant.Sample(chip);  // desired 6
  EXPECT_EQ(host.Status() & 0x40, 0x40);
}

TEST(Lm629Chip, IndexCapture_SipThenPulse_RdipReadsPosition) {
  Lm629Chip chip;
  Host host(chip);
  chip.SetEncoder({100, false, 0});
  chip.HardwareReset();
  host.ResetCheck();                  // home = 100
  chip.SetEncoder({200, true, 150});  // pulse before SIP: not captured
  chip.Step();
  EXPECT_EQ(host.Status(), 0x80);
  host.Command(Lm629Command::kSetIndexPosition);
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals) & 0x0001, 0x0001);
  chip.Step();  // the earlier pulse was consumed
  EXPECT_EQ(host.Status(), 0x80);
  chip.SetEncoder({1500, true, 1334});
  chip.Step();
  EXPECT_EQ(host.Status(), 0x88);
  EXPECT_EQ(host.Read32(Lm629Command::kReadIndexPosition), 1234u);
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals) & 0x0001, 0x0000);
  EXPECT_EQ(host.Read32(Lm629Command::kReadRealPosition), 1400u);
}

TEST(Lm629Chip, WrapAround_RealPositionLeavesRange) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  chip.SetEncoder({0x3FFFFFFF, false, 0});
  chip.Step();
  EXPECT_EQ(host.Status(), 0x80);
  chip.SetEncoder({0x40000000, false, 0});
  chip.Step();
  EXPECT_EQ(host.Status(), 0x90);
}

TEST(Lm629Chip, DefineHome_RealAndDesiredBecomeZero) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  chip.SetEncoder({500, false, 0});
  chip.Step();
  EXPECT_EQ(host.Read32(Lm629Command::kReadRealPosition), 500u);
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredPosition), 500u);  // motor off: follows
  host.Command(Lm629Command::kDefineHome);
  EXPECT_EQ(host.Read32(Lm629Command::kReadRealPosition), 0u);
  EXPECT_EQ(host.Read32(Lm629Command::kReadDesiredPosition), 0u);
  chip.SetEncoder({490, false, 0});
  chip.Step();
  EXPECT_EQ(host.Read32(Lm629Command::kReadRealPosition), static_cast<uint32_t>(-10));
  EXPECT_EQ(host.Read16(Lm629Command::kReadRealVelocity), static_cast<uint16_t>(-10));
}

TEST(Lm629Chip, Mski_GatesHostInterruptOnly) {
  Lm629Chip chip;
  Host host(chip);
  chip.Advance(kResetNs);
  EXPECT_TRUE(chip.host_interrupt());  // 84h with trajectory complete enabled
  host.Command(Lm629Command::kMaskInterrupts);
  host.Word(0x0000);
  host.WaitNotBusy();
  EXPECT_FALSE(chip.host_interrupt());
  EXPECT_EQ(host.Status(), 0x84);  // flags are set regardless of the mask
  host.Command(Lm629Command::kMaskInterrupts);
  host.Word(0xFFFF);  // bits outside 1-6 ignored
  EXPECT_TRUE(chip.host_interrupt());
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals), 0x8584);
}

TEST(Lm629Chip, Rsti_ZeroBitsClearOthersKept) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  ASSERT_TRUE(host.port().WriteData(0x00).has_value());  // command error
  host.Command(Lm629Command::kLoadTrajectory);
  host.Word(0x0100);
  host.Command(Lm629Command::kStartMotion);  // motor off again: bit 2
  host.WaitNotBusy();
  EXPECT_EQ(host.Status(), 0x86);
  host.Rsti(static_cast<uint16_t>(~lm629::kStatusTrajectoryComplete));  // clear bit 2 only
  host.WaitNotBusy();
  EXPECT_EQ(host.Status(), 0x82);
}

TEST(Lm629Chip, Rdsum_ReadsLimitedIntegralTerm) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.Command(Lm629Command::kLoadFilter);
  host.Word(0x0005);  // ki and il
  host.Word(1000);
  host.Word(300);
  host.Command(Lm629Command::kUpdateFilter);
  host.SyncToSample();
  host.Move(0x10000, 0x10000, 1000);
  IntegratorPlant plant;
  plant.stalled = true;
  // Desired 1, 2, 3, ... error sum 1 + 2 + ... + 22 = 253 < 256 -> 0; at 23: 276 -> 1000
  // clamped to il = 300.
  for (int i = 0; i < 22; ++i)
    plant.Sample(chip);
  EXPECT_EQ(host.Read16(Lm629Command::kReadIntegrationSum), 0u);
  plant.Sample(chip);
  EXPECT_EQ(host.Read16(Lm629Command::kReadIntegrationSum), 300u);
}

TEST(Lm629Chip, Port12_ClearsEightBitSignal) {
  Lm629Chip chip;
  Host host(chip);
  host.ResetCheck();
  host.Command(Lm629Command::kPort12);
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals) & 0x0100, 0x0000);
  host.Command(Lm629Command::kPort8);
  EXPECT_EQ(host.Read16(Lm629Command::kReadSignals) & 0x0100, 0x0100);
}

TEST(Lm629Chip, SampleClock_8MHz_256us) {
  Lm629Chip chip;
  chip.Advance(kSampleNs - 1);
  EXPECT_EQ(chip.samples(), 0);
  chip.Advance(1);
  EXPECT_EQ(chip.samples(), 1);
  chip.Step();
  EXPECT_EQ(chip.samples(), 2);
  EXPECT_EQ(chip.clock(), 2 * 2048);
}

// 6 MHz: 2048 clocks = 341333.33 ns; sub-clock remainders carry across calls; busy is
// 20 µs = 120 clocks.
TEST(Lm629Chip, SampleClock_6MHz_CarriesRemainder) {
  Lm629Chip chip(Lm629Chip::Params{.clock_hz = 6'000'000});
  chip.Advance(341'333);
  EXPECT_EQ(chip.clock(), 2047);
  EXPECT_EQ(chip.samples(), 0);
  chip.Advance(1);
  EXPECT_EQ(chip.clock(), 2048);
  EXPECT_EQ(chip.samples(), 1);
  for (int i = 0; i < 1000; ++i)
    chip.Advance(341);  // 341 µs total + 1.33 µs remainder
  chip.Advance(1'000'000);
  Host host(chip);
  host.Rsti();
  host.WaitNotBusy();
  ASSERT_TRUE(host.port().WriteCommand(Lm629Command::kDefineHome).has_value());
  const int64_t start = chip.clock();
  while (chip.busy())
    chip.Advance(1);
  EXPECT_GE(chip.clock() - start, 120);
  EXPECT_LE(chip.clock() - start, 121);
}

// With port_access_ns the port itself costs time, so a driver that only polls the status
// byte (never calls Advance) still sees busy clear.
TEST(Lm629Chip, PortAccessTime_BusyPollTerminates) {
  Lm629Chip chip(Lm629Chip::Params{.port_access_ns = 1'000});
  lm629::Lm629Port& port = chip;
  int polls = 0;
  while (port.ReadStatus().value() != 0x84 && polls < 10'000)
    ++polls;
  EXPECT_EQ(polls, 999);  // reads at 1..999 µs see 00h, the one at 1 ms sees 84h
  ASSERT_TRUE(port.WriteCommand(Lm629Command::kDefineHome).has_value());
  polls = 0;
  while ((port.ReadStatus().value() & 1) != 0 && polls < 1'000)
    ++polls;
  EXPECT_EQ(polls, 19);  // busy 20 µs: reads at +1..+19 µs see it
}

}  // namespace
}  // namespace tvs::sim
