#include "tools/tvsctl/eds_names.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "protocol/result_matchers.h"

namespace tvs::tvsctl {
namespace {

using ::testing::ElementsAre;
using tvs::testing::IsError;
using tvs::testing::IsOkAndHolds;

constexpr std::string_view kEds = R"([FileInfo]
FileName=x.eds

[1017]
ParameterName=Producer heartbeat time
ObjectType=0x7
DataType=0x0006

[1018]
ParameterName=Identity object
ObjectType=0x9
SubNumber=2

[1018sub0]
ParameterName=Highest sub-index supported
DataType=0x0005

[1018sub1]
ParameterName=Vendor-ID
DataType=0x0007

[1A00]
ParameterName=TPDO1 mapping
ObjectType=0x9

[1A00sub0]
ParameterName=Highest sub-index supported
DataType=0x0005
)";

TEST(EdsNames, Find_VarByNameIgnoringCaseAndBlanks) {
  const EdsNames names = EdsNames::Parse(kEds);
  auto o = names.Find("producer_heartbeat_time");
  ASSERT_TRUE(o.has_value());
  EXPECT_EQ(o->index, 0x1017);
  EXPECT_EQ(o->sub, 0);
  EXPECT_EQ(ValueTypeOf(o->data_type), ValueType::kU16);
}

TEST(EdsNames, Find_SubByRecordDotSubOrUniqueSubName) {
  const EdsNames names = EdsNames::Parse(kEds);
  auto o = names.Find("Identity object.Vendor-ID");
  ASSERT_TRUE(o.has_value());
  EXPECT_EQ(o->index, 0x1018);
  EXPECT_EQ(o->sub, 1);
  auto alone = names.Find("vendorid");
  ASSERT_TRUE(alone.has_value());
  EXPECT_EQ(alone->sub, 1);
}

TEST(EdsNames, Find_AmbiguousAndUnknown_Explain) {
  const EdsNames names = EdsNames::Parse(kEds);
  EXPECT_THAT(names.Find("Highest sub-index supported"),
              IsError(std::string("object name 'Highest sub-index supported' is ambiguous; use "
                                  "'<record>.<sub>' or INDEX:SUB")));
  EXPECT_THAT(names.Find("Nope"), IsError(std::string("no object named 'Nope' in the EDS")));
  EXPECT_THAT(names.Find("Identity object"),
              IsError(std::string("no object named 'Identity object' in the EDS")));
}

TEST(EdsNames, Builtin_HasDeviceNameAsString) {
  const EdsObject* o = EdsNames::Builtin().Find(0x1008, 0);
  ASSERT_NE(o, nullptr);
  EXPECT_EQ(ValueTypeOf(o->data_type), ValueType::kStr);
  auto hb = EdsNames::Builtin().Find("Producer heartbeat time");
  ASSERT_TRUE(hb.has_value());
  EXPECT_EQ(hb->index, 0x1017);
}

TEST(ParseIndexSub, HexWithAndWithout0x) {
  EXPECT_EQ(ParseIndexSub("1008:0"), std::make_pair(uint16_t{0x1008}, uint8_t{0}));
  EXPECT_EQ(ParseIndexSub("0x1A00:10"), std::make_pair(uint16_t{0x1A00}, uint8_t{0x10}));
  EXPECT_EQ(ParseIndexSub("0x6041"), std::make_pair(uint16_t{0x6041}, uint8_t{0}));
  EXPECT_EQ(ParseIndexSub("Producer heartbeat time"), std::nullopt);
  EXPECT_EQ(ParseIndexSub("10000:0"), std::nullopt);
  EXPECT_EQ(ParseIndexSub("1008:100"), std::nullopt);
}

TEST(EncodeValue, IntegersLittleEndianWithRangeCheck) {
  EXPECT_THAT(EncodeValue(ValueType::kU16, "1000"), IsOkAndHolds(ElementsAre(0xE8, 0x03)));
  EXPECT_THAT(EncodeValue(ValueType::kU32, "0x80000185"),
              IsOkAndHolds(ElementsAre(0x85, 0x01, 0x00, 0x80)));
  EXPECT_THAT(EncodeValue(ValueType::kI32, "-2"),
              IsOkAndHolds(ElementsAre(0xFE, 0xFF, 0xFF, 0xFF)));
  EXPECT_THAT(EncodeValue(ValueType::kI8, "-128"), IsOkAndHolds(ElementsAre(0x80)));
  EXPECT_THAT(EncodeValue(ValueType::kU8, "256"),
              IsError(std::string("value '256' is not a u8 (0..255)")));
  EXPECT_THAT(EncodeValue(ValueType::kU16, "-1"),
              IsError(std::string("value '-1' is not a u16 (0..65535)")));
}

TEST(EncodeValue, StrAndHex) {
  EXPECT_THAT(EncodeValue(ValueType::kStr, "ab"), IsOkAndHolds(ElementsAre('a', 'b')));
  EXPECT_THAT(EncodeValue(ValueType::kHex, "01 0a FF"), IsOkAndHolds(ElementsAre(1, 10, 255)));
  EXPECT_THAT(EncodeValue(ValueType::kHex, "123"),
              IsError(std::string("hex value '123' has an odd number of digits")));
  EXPECT_THAT(EncodeValue(ValueType::kAuto, "1"),
              IsError(std::string("writing needs --type (u8|u16|u32|i8|i16|i32|str|hex)")));
}

TEST(FormatValue, AllTypes) {
  EXPECT_EQ(FormatValue(ValueType::kU32, {0x92, 0x01, 0x02, 0x00}), "131474 (0x00020192)");
  EXPECT_EQ(FormatValue(ValueType::kU16, {0xE8, 0x03}), "1000 (0x03E8)");
  EXPECT_EQ(FormatValue(ValueType::kI16, {0xFF, 0xFF}), "-1");
  EXPECT_EQ(FormatValue(ValueType::kI32, {0xCE, 0xFF, 0xFF, 0xFF}), "-50");
  EXPECT_EQ(FormatValue(ValueType::kStr, {'T', 'V', 'S'}), "TVS");
  EXPECT_EQ(FormatValue(ValueType::kHex, {0x01, 0xAB}), "01 AB");
  EXPECT_EQ(FormatValue(ValueType::kAuto, {'T', 'V', 'S'}), "TVS");
  EXPECT_EQ(FormatValue(ValueType::kAuto, {0x05}), "5 (0x05)");
  EXPECT_EQ(FormatValue(ValueType::kAuto, {0x00, 0x01, 0x02}), "00 01 02");
}

}  // namespace
}  // namespace tvs::tvsctl
