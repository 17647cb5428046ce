#include "lm629/commands.h"

#include <gtest/gtest.h>

#include <set>

namespace tvs::lm629 {
namespace {

// Codes from datasheet Table 2 (TI SNVS781C), one literal per command.
TEST(Lm629Command, Codes_MatchDatasheetTable2) {
  EXPECT_EQ(CommandCode(Lm629Command::kReset), 0x00);
  EXPECT_EQ(CommandCode(Lm629Command::kStartMotion), 0x01);
  EXPECT_EQ(CommandCode(Lm629Command::kDefineHome), 0x02);
  EXPECT_EQ(CommandCode(Lm629Command::kSetIndexPosition), 0x03);
  EXPECT_EQ(CommandCode(Lm629Command::kUpdateFilter), 0x04);
  EXPECT_EQ(CommandCode(Lm629Command::kPort8), 0x05);
  EXPECT_EQ(CommandCode(Lm629Command::kPort12), 0x06);
  EXPECT_EQ(CommandCode(Lm629Command::kReadDesiredVelocity), 0x07);
  EXPECT_EQ(CommandCode(Lm629Command::kReadDesiredPosition), 0x08);
  EXPECT_EQ(CommandCode(Lm629Command::kReadIndexPosition), 0x09);
  EXPECT_EQ(CommandCode(Lm629Command::kReadRealPosition), 0x0A);
  EXPECT_EQ(CommandCode(Lm629Command::kReadRealVelocity), 0x0B);
  EXPECT_EQ(CommandCode(Lm629Command::kReadSignals), 0x0C);
  EXPECT_EQ(CommandCode(Lm629Command::kReadIntegrationSum), 0x0D);
  EXPECT_EQ(CommandCode(Lm629Command::kLoadPositionErrorForStop), 0x1A);
  EXPECT_EQ(CommandCode(Lm629Command::kLoadPositionErrorForInterrupt), 0x1B);
  EXPECT_EQ(CommandCode(Lm629Command::kMaskInterrupts), 0x1C);
  EXPECT_EQ(CommandCode(Lm629Command::kResetInterrupts), 0x1D);
  EXPECT_EQ(CommandCode(Lm629Command::kLoadFilter), 0x1E);
  EXPECT_EQ(CommandCode(Lm629Command::kLoadTrajectory), 0x1F);
  EXPECT_EQ(CommandCode(Lm629Command::kSetBreakpointAbsolute), 0x20);
  EXPECT_EQ(CommandCode(Lm629Command::kSetBreakpointRelative), 0x21);
}

TEST(Lm629Command, Table_HasEveryCodeOnceWithDatasheetMnemonic) {
  std::set<uint8_t> codes;
  for (const CommandInfo& info : kCommandTable) {
    EXPECT_TRUE(codes.insert(CommandCode(info.command)).second) << info.mnemonic;
    EXPECT_EQ(&Info(info.command), &info) << info.mnemonic;
  }
  EXPECT_EQ(codes.size(), 22u);
  EXPECT_EQ(Mnemonic(Lm629Command::kLoadFilter), "LFIL");
  EXPECT_EQ(Mnemonic(Lm629Command::kReadSignals), "RDSIGS");
  EXPECT_EQ(Mnemonic(Lm629Command::kLoadPositionErrorForStop), "LPES");
}

// Host data byte counts from datasheet Table 2 (bytes / 2 = words).
TEST(Lm629Command, WordCounts_MatchHostDataColumn) {
  auto words = [](Lm629Command c) {
    const CommandInfo& i = Info(c);
    return std::make_tuple(i.direction, i.min_words, i.max_words);
  };
  using D = DataDirection;
  EXPECT_EQ(words(Lm629Command::kReset), std::make_tuple(D::kNone, 0, 0));
  EXPECT_EQ(words(Lm629Command::kLoadPositionErrorForInterrupt), std::make_tuple(D::kWrite, 1, 1));
  EXPECT_EQ(words(Lm629Command::kSetBreakpointAbsolute), std::make_tuple(D::kWrite, 2, 2));
  EXPECT_EQ(words(Lm629Command::kLoadFilter), std::make_tuple(D::kWrite, 1, 5));      // 2-10 bytes
  EXPECT_EQ(words(Lm629Command::kLoadTrajectory), std::make_tuple(D::kWrite, 1, 7));  // 2-14
  EXPECT_EQ(words(Lm629Command::kReadSignals), std::make_tuple(D::kRead, 1, 1));
  EXPECT_EQ(words(Lm629Command::kReadIndexPosition), std::make_tuple(D::kRead, 2, 2));
  EXPECT_EQ(words(Lm629Command::kReadRealVelocity), std::make_tuple(D::kRead, 1, 1));
  EXPECT_EQ(words(Lm629Command::kReadDesiredVelocity), std::make_tuple(D::kRead, 2, 2));
  EXPECT_FALSE(Info(Lm629Command::kPort8).allowed_during_motion);
}

TEST(Lm629Command, FindCommand_UndefinedCode_ReturnsNullopt) {
  EXPECT_FALSE(FindCommand(0x0E).has_value());
  EXPECT_FALSE(FindCommand(0x22).has_value());
  EXPECT_FALSE(FindCommand(0xFF).has_value());
  ASSERT_TRUE(FindCommand(0x1F).has_value());
  EXPECT_EQ(FindCommand(0x1F)->mnemonic, "LTRJ");
}

// Datasheet p14/p18/p19: "the first byte written/read is the more significant".
TEST(DataWords, WordAndLong_HighFirst) {
  EXPECT_EQ(WordToBytes(0x1E08), (std::array<uint8_t, 2>{0x1E, 0x08}));
  EXPECT_EQ(BytesToWord(0x12, 0x34), 0x1234);
  // Datasheet example velocity 0006D3A0h (datasheet user-units worked example, 6 MHz).
  EXPECT_EQ(LongToWords(0x0006D3A0), (std::array<uint16_t, 2>{0x0006, 0xD3A0}));
  EXPECT_EQ(WordsToLong(0x0006, 0xD3A0), 0x0006D3A0u);
  EXPECT_EQ(LongToWords(static_cast<uint32_t>(kMinPositionCounts)),
            (std::array<uint16_t, 2>{0xC000, 0x0000}));
}

TEST(StatusByte, Decode_ResetValue84h_MotorOffAndTrajectoryComplete) {
  const StatusByte s = StatusByte::Decode(0x84);
  EXPECT_TRUE(s.motor_off);
  EXPECT_TRUE(s.trajectory_complete);
  EXPECT_FALSE(s.busy);
  EXPECT_FALSE(s.breakpoint_reached);
  EXPECT_FALSE(s.command_error);
  EXPECT_EQ(s.Encode(), 0x84);
}

TEST(StatusByte, Decode_EachBit_MapsToItsField) {
  EXPECT_TRUE(StatusByte::Decode(0x01).busy);
  EXPECT_TRUE(StatusByte::Decode(0x02).command_error);
  EXPECT_TRUE(StatusByte::Decode(0x04).trajectory_complete);
  EXPECT_TRUE(StatusByte::Decode(0x08).index_pulse);
  EXPECT_TRUE(StatusByte::Decode(0x10).wrap_around);
  EXPECT_TRUE(StatusByte::Decode(0x20).position_error);
  EXPECT_TRUE(StatusByte::Decode(0x40).breakpoint_reached);
  EXPECT_TRUE(StatusByte::Decode(0x80).motor_off);
  EXPECT_EQ(StatusByte::Decode(0x01), (StatusByte{.busy = true}));
  for (int raw = 0; raw < 256; ++raw) {
    EXPECT_EQ(StatusByte::Decode(static_cast<uint8_t>(raw)).Encode(), raw);
  }
}

TEST(InterruptSet, MskiAndRsti_Words) {
  EXPECT_EQ(MskiWord(InterruptSet::None()), 0x0000);  // MEN: MSKI 0000h masks all
  EXPECT_EQ(MskiWord(InterruptSet::All()), 0x007E);
  EXPECT_EQ(RstiWord(InterruptSet::All()), 0x0000);  // every driver: RSTI 0000h clears all
  // Clear only trajectory complete (bit 2): keep 1, 3-6.
  EXPECT_EQ(RstiWord(InterruptSet{.trajectory_complete = true}), 0x007A);
  EXPECT_EQ(RstiWord(InterruptSet::None()), 0x007E);
  // krobot: command error, trajectory complete, position error, breakpoint.
  EXPECT_EQ(MskiWord(InterruptSet{.command_error = true,
                                  .trajectory_complete = true,
                                  .position_error = true,
                                  .breakpoint_reached = true}),
            0x0066);
  EXPECT_EQ(InterruptSet::FromBits(0x0066).Bits(), 0x0066);
}

TEST(Signals, Decode_EachBit_MapsToItsField) {
  EXPECT_TRUE(Signals::Decode(0x8000).host_interrupt);
  EXPECT_TRUE(Signals::Decode(0x4000).acceleration_loaded);
  EXPECT_TRUE(Signals::Decode(0x2000).update_filter_pending);
  EXPECT_TRUE(Signals::Decode(0x1000).forward_direction);
  EXPECT_TRUE(Signals::Decode(0x0800).velocity_mode);
  EXPECT_TRUE(Signals::Decode(0x0400).on_target);
  EXPECT_TRUE(Signals::Decode(0x0200).stop_on_position_error);
  EXPECT_TRUE(Signals::Decode(0x0100).eight_bit_output);
  EXPECT_TRUE(Signals::Decode(0x0080).status.motor_off);
  EXPECT_TRUE(Signals::Decode(0x0002).status.command_error);
  EXPECT_TRUE(Signals::Decode(0x0001).acquire_next_index);
  EXPECT_FALSE(Signals::Decode(0x0001).status.busy);  // bit 0 is not busy in RDSIGS
  for (int raw = 0; raw < 0x10000; raw += 0x0101) {
    EXPECT_EQ(Signals::Decode(static_cast<uint16_t>(raw)).Encode(), raw);
  }
}

// After reset: 8-bit mode, motor off, trajectory complete (LM629 datasheet p14, p23).
TEST(Signals, Decode_AfterReset0184h) {
  const Signals s = Signals::Decode(0x0184);
  EXPECT_TRUE(s.eight_bit_output);
  EXPECT_TRUE(s.status.motor_off);
  EXPECT_TRUE(s.status.trajectory_complete);
  EXPECT_FALSE(s.on_target);
  EXPECT_FALSE(s.velocity_mode);
}

TEST(FilterControlWord, AllCoefficients_Ds0_Is000Fh) {
  // slgrobotics/eftl93 LFIL 000Fh + kp, ki, kd, il.
  const FilterControlWord w = FilterControlWord().WithDerivativeSampling(0).LoadAll();
  EXPECT_EQ(w.word(), 0x000F);
  EXPECT_EQ(w.DataWordCount(), 5);
  EXPECT_EQ(FilterControlWord().LoadKp().LoadKi().LoadKd().LoadIl(), w);
}

TEST(FilterControlWord, AN693Example_KpOnly_Is0008h) {
  const FilterControlWord w = FilterControlWord().LoadKp();
  EXPECT_EQ(w.word(), 0x0008);
  EXPECT_EQ(w.DataWordCount(), 2);
}

TEST(FilterControlWord, DerivativeSampling_HighByte) {
  const FilterControlWord w = FilterControlWord().WithDerivativeSampling(0xFF).LoadKd();
  EXPECT_EQ(w.word(), 0xFF02);
  EXPECT_EQ(w.derivative_sampling(), 0xFF);
  EXPECT_EQ(FilterControlWord().LoadKi().WithDerivativeSampling(3).word(), 0x0304);
}

TEST(FilterControlWord, FromWord_DecodesFlags) {
  const FilterControlWord w = FilterControlWord::FromWord(0x0A0D);
  EXPECT_EQ(w.derivative_sampling(), 0x0A);
  EXPECT_TRUE(w.loads_kp());
  EXPECT_TRUE(w.loads_ki());
  EXPECT_FALSE(w.loads_kd());
  EXPECT_TRUE(w.loads_il());
  EXPECT_EQ(FilterDataWordCount(0x0A0D), 4);
  EXPECT_EQ(FilterDataWordCount(0x00F0), 1);  // bits 7-4 unused
}

// Typical words from the datasheet (p19-20), AN-693 and the ULC, eftl93 and krobot drivers.
TEST(TrajectoryControlWord, TypicalWords_MatchDrivers) {
  using T = TrajectoryControlWord;
  EXPECT_EQ(T().LoadAcceleration().LoadVelocity().LoadPosition().word(), 0x002A);
  EXPECT_EQ(T().LoadAcceleration().LoadVelocity().LoadPosition(Reference::kRelative).word(),
            0x002B);
  EXPECT_EQ(T().LoadVelocity().LoadPosition().word(), 0x000A);  // AN-693
  EXPECT_EQ(T().VelocityMode(Direction::kForward).LoadAcceleration().LoadVelocity().word(), 0x1828);
  EXPECT_EQ(T().VelocityMode(Direction::kReverse).LoadVelocity().word(), 0x0808);
  EXPECT_EQ(T().VelocityMode(Direction::kForward).LoadVelocity().word(), 0x1808);  // eftl93
  EXPECT_EQ(T().Stop(StopMode::kSmoothly).word(), 0x0400);
  EXPECT_EQ(T().Stop(StopMode::kAbruptly).word(), 0x0200);
  EXPECT_EQ(T().Stop(StopMode::kMotorOff).word(), 0x0100);
  EXPECT_EQ(T().LoadPosition().word(), 0x0002);  // ULC: position-only update while moving
  EXPECT_EQ(T().word(), 0x0000);                 // slgrobotics loop phasing
}

TEST(TrajectoryControlWord, RelativeFlags_AndOverrides) {
  using T = TrajectoryControlWord;
  EXPECT_EQ(T().LoadAcceleration(Reference::kRelative).word(), 0x0030);
  EXPECT_EQ(T().LoadVelocity(Reference::kRelative).word(), 0x000C);
  // A later call replaces the earlier choice instead of OR-ing conflicting bits in.
  EXPECT_EQ(T().Stop(StopMode::kSmoothly).Stop(StopMode::kMotorOff).word(), 0x0100);
  EXPECT_EQ(T().VelocityMode(Direction::kForward).VelocityMode(Direction::kReverse).word(), 0x0800);
  EXPECT_EQ(T().VelocityMode(Direction::kForward).PositionMode().word(), 0x0000);
  EXPECT_EQ(T().LoadPosition(Reference::kRelative).LoadPosition().word(), 0x0002);
}

TEST(TrajectoryControlWord, FromWord_DecodesEveryField) {
  const TrajectoryControlWord w = TrajectoryControlWord::FromWord(0x143B);
  EXPECT_TRUE(w.velocity_mode() == false);
  EXPECT_EQ(w.direction(), Direction::kForward);
  EXPECT_EQ(w.stop(), StopMode::kSmoothly);
  EXPECT_TRUE(w.loads_acceleration());
  EXPECT_EQ(w.acceleration_reference(), Reference::kRelative);
  EXPECT_TRUE(w.loads_velocity());
  EXPECT_EQ(w.velocity_reference(), Reference::kAbsolute);
  EXPECT_TRUE(w.loads_position());
  EXPECT_EQ(w.position_reference(), Reference::kRelative);
  EXPECT_EQ(w.DataWordCount(), 7);
  EXPECT_TRUE(w.stop_bits_valid());
  EXPECT_FALSE(TrajectoryControlWord::FromWord(0x0600).stop_bits_valid());
  EXPECT_EQ(TrajectoryControlWord::FromWord(0x0600).stop(), StopMode::kNone);
  EXPECT_EQ(TrajectoryDataWordCount(0x0400), 1);
  EXPECT_EQ(TrajectoryDataWordCount(0x1828), 5);
}

}  // namespace
}  // namespace tvs::lm629
