#include "protocol/can_frame.h"

#include <gtest/gtest.h>

#include "protocol/result_matchers.h"

namespace tvs::protocol {

// gtest prints enums as numbers unless told otherwise.
void PrintTo(CanTextError e, std::ostream* os) { *os << Describe(e); }

namespace {

using ::tvs::testing::IsError;
using ::tvs::testing::IsOk;

CanFrame Parse(std::string_view text) {
  auto r = ParseCanFrame(text);
  EXPECT_THAT(r, IsOk()) << text;
  return r.value_or(CanFrame{});
}

TEST(CanFrameText, StandardData_RoundTripsUpperCase) {
  const CanFrame f = Parse("123#deadbeef");
  EXPECT_EQ(f.id, 0x123u);
  EXPECT_FALSE(f.extended);
  EXPECT_FALSE(f.rtr);
  EXPECT_EQ(f.len, 4);
  EXPECT_EQ(f.data, (std::array<uint8_t, 8>{0xDE, 0xAD, 0xBE, 0xEF, 0, 0, 0, 0}));
  EXPECT_EQ(ToString(f), "123#DEADBEEF");
}

TEST(CanFrameText, EightDigitId_IsExtended) {
  const CanFrame f = Parse("12345678#00");
  EXPECT_TRUE(f.extended);
  EXPECT_EQ(f.id, 0x12345678u);
  EXPECT_EQ(f.len, 1);
  EXPECT_EQ(ToString(f), "12345678#00");
}

TEST(CanFrameText, SmallExtendedId_KeepsEightDigits) {
  EXPECT_EQ(ToString(Parse("00000123#")), "00000123#");
}

TEST(CanFrameText, EmptyData_IsZeroLength) {
  const CanFrame f = Parse("123#");
  EXPECT_EQ(f.len, 0);
  EXPECT_EQ(ToString(f), "123#");
}

TEST(CanFrameText, Remote_WithAndWithoutLength) {
  const CanFrame r0 = Parse("123#R");
  EXPECT_TRUE(r0.rtr);
  EXPECT_EQ(r0.len, 0);
  EXPECT_EQ(ToString(r0), "123#R");
  const CanFrame r8 = Parse("701#R8");
  EXPECT_TRUE(r8.rtr);
  EXPECT_EQ(r8.len, 8);
  EXPECT_EQ(r8.data, (std::array<uint8_t, 8>{}));
  EXPECT_EQ(ToString(r8), "701#R8");
}

TEST(CanFrameText, DotsBetweenBytes_AreAccepted) {
  EXPECT_EQ(ToString(Parse("601#40.00.10.00")), "601#40001000");
}

TEST(CanFrameText, SdoRequest_MatchesCansendForm) {
  const CanFrame f = Parse("601#4000100000000000");
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.data[0], 0x40);
  EXPECT_EQ(f.data[2], 0x10);
  EXPECT_EQ(ToString(f), "601#4000100000000000");
}

TEST(CanFrameText, Malformed_ReportsSpecificError) {
  EXPECT_THAT(ParseCanFrame(""), IsError(CanTextError::kMissingSeparator));
  EXPECT_THAT(ParseCanFrame("123DEADBEEF"), IsError(CanTextError::kMissingSeparator));
  EXPECT_THAT(ParseCanFrame("#00"), IsError(CanTextError::kBadId));
  EXPECT_THAT(ParseCanFrame("12#00"), IsError(CanTextError::kBadId));
  EXPECT_THAT(ParseCanFrame("1234#00"), IsError(CanTextError::kBadId));
  EXPECT_THAT(ParseCanFrame("12G#00"), IsError(CanTextError::kBadId));
  EXPECT_THAT(ParseCanFrame("800#00"), IsError(CanTextError::kIdOutOfRange));
  EXPECT_THAT(ParseCanFrame("20000000#00"), IsError(CanTextError::kIdOutOfRange));
  EXPECT_THAT(ParseCanFrame("123#0"), IsError(CanTextError::kOddDigits));
  EXPECT_THAT(ParseCanFrame("123#0.0"), IsError(CanTextError::kOddDigits));
  EXPECT_THAT(ParseCanFrame("123#GG"), IsError(CanTextError::kBadHex));
  EXPECT_THAT(ParseCanFrame("123#00 "), IsError(CanTextError::kBadHex));
  EXPECT_THAT(ParseCanFrame("123#001122334455667788"), IsError(CanTextError::kTooLong));
  EXPECT_THAT(ParseCanFrame("123#R9"), IsError(CanTextError::kBadRtrLength));
  EXPECT_THAT(ParseCanFrame("123#R12"), IsError(CanTextError::kBadRtrLength));
  EXPECT_THAT(ParseCanFrame("123##1DEAD"), IsError(CanTextError::kCanFdUnsupported));
}

TEST(CanFrameText, EveryError_HasADescription) {
  for (int e = 0; e <= static_cast<int>(CanTextError::kCanFdUnsupported); ++e) {
    EXPECT_NE(Describe(static_cast<CanTextError>(e)), "unknown error");
  }
}

TEST(CanFrame, MakeCanFrame_ZeroesBytesPastLength) {
  auto f = MakeCanFrame(0x181, {1, 2});
  ASSERT_THAT(f, IsOk());
  EXPECT_EQ(f.value(), Parse("181#0102"));
  EXPECT_THAT(MakeCanFrame(0x181, {1, 2, 3, 4, 5, 6, 7, 8, 9}), IsError(CanTextError::kTooLong));
  EXPECT_THAT(MakeCanFrame(0x800, {}), IsError(CanTextError::kIdOutOfRange));
}

}  // namespace
}  // namespace tvs::protocol
