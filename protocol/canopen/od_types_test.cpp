#include "protocol/canopen/od_types.h"

#include <gtest/gtest.h>

#include <array>

namespace tvs::protocol::canopen {
namespace {

constexpr OdEntry kSorted[] = {
    {.index = 0x1000, .sub = 0, .name = "Device type"},
    OdHighestSubIndex(0x1018, OdObjectType::kRecord, "Identity object", 1),
    {.index = 0x1018, .sub = 1, .name = "Vendor-ID", .object_type = OdObjectType::kRecord},
};
static_assert(IsSortedByIndexAndSub(kSorted));

constexpr OdEntry kDuplicate[] = {
    {.index = 0x1000, .sub = 0, .name = "a"},
    {.index = 0x1000, .sub = 0, .name = "b"},
};
static_assert(!IsSortedByIndexAndSub(kDuplicate));

constexpr OdEntry kSubsOutOfOrder[] = {
    {.index = 0x1018, .sub = 2, .name = "a", .object_type = OdObjectType::kRecord},
    {.index = 0x1018, .sub = 1, .name = "b", .object_type = OdObjectType::kRecord},
};
static_assert(!IsSortedByIndexAndSub(kSubsOutOfOrder));

TEST(OdTypes, TypeCodes_MatchCiA301) {
  EXPECT_EQ(static_cast<uint16_t>(OdDataType::kBoolean), 0x0001);
  EXPECT_EQ(static_cast<uint16_t>(OdDataType::kInteger32), 0x0004);
  EXPECT_EQ(static_cast<uint16_t>(OdDataType::kUnsigned8), 0x0005);
  EXPECT_EQ(static_cast<uint16_t>(OdDataType::kReal32), 0x0008);
  EXPECT_EQ(static_cast<uint16_t>(OdDataType::kVisibleString), 0x0009);
  EXPECT_EQ(static_cast<uint16_t>(OdDataType::kDomain), 0x000F);
  EXPECT_EQ(static_cast<uint8_t>(OdObjectType::kVar), 0x07);
  EXPECT_EQ(static_cast<uint8_t>(OdObjectType::kArray), 0x08);
  EXPECT_EQ(static_cast<uint8_t>(OdObjectType::kRecord), 0x09);
}

TEST(OdTypes, FixedSize_PerType) {
  EXPECT_EQ(FixedSize(OdDataType::kBoolean), 1u);
  EXPECT_EQ(FixedSize(OdDataType::kInteger8), 1u);
  EXPECT_EQ(FixedSize(OdDataType::kUnsigned16), 2u);
  EXPECT_EQ(FixedSize(OdDataType::kInteger32), 4u);
  EXPECT_EQ(FixedSize(OdDataType::kReal32), 4u);
  EXPECT_EQ(FixedSize(OdDataType::kVisibleString), 0u);
  EXPECT_EQ(FixedSize(OdDataType::kDomain), 0u);
}

TEST(OdTypes, Access_ReadableWritable) {
  EXPECT_TRUE(IsReadable(OdAccess::kConst));
  EXPECT_FALSE(IsReadable(OdAccess::kWo));
  EXPECT_FALSE(IsWritable(OdAccess::kConst));
  EXPECT_FALSE(IsWritable(OdAccess::kRo));
  EXPECT_TRUE(IsWritable(OdAccess::kRww));
  EXPECT_TRUE(IsWritable(OdAccess::kRwr));
  EXPECT_EQ(EdsAccessName(OdAccess::kRww), "rww");
  EXPECT_EQ(EdsAccessName(OdAccess::kConst), "const");
  EXPECT_EQ(DataTypeName(OdDataType::kVisibleString), "VISIBLE_STRING");
}

TEST(OdTypes, MaxSize_StringTakesLargerOfCapacityAndDefault) {
  EXPECT_EQ(MaxSize({.type = OdDataType::kVisibleString, .default_string = "TVS"}), 3u);
  EXPECT_EQ(MaxSize({.type = OdDataType::kVisibleString, .default_string = "TVS", .capacity = 32}),
            32u);
  EXPECT_EQ(MaxSize({.type = OdDataType::kInteger16}), 2u);
}

TEST(OdTypes, PdoMapping_DirectionFromAccess) {
  constexpr OdEntry ro{.access = OdAccess::kRo, .pdo_mappable = true};
  constexpr OdEntry rw{.access = OdAccess::kRw, .pdo_mappable = true};
  constexpr OdEntry rwr{.access = OdAccess::kRwr, .pdo_mappable = true};
  constexpr OdEntry rww{.access = OdAccess::kRww, .pdo_mappable = true};
  constexpr OdEntry rw_unmappable{.access = OdAccess::kRw};
  EXPECT_TRUE(CanMapToTpdo(ro));
  EXPECT_FALSE(CanMapToRpdo(ro));
  EXPECT_TRUE(CanMapToTpdo(rw));
  EXPECT_TRUE(CanMapToRpdo(rw));
  EXPECT_TRUE(CanMapToTpdo(rwr));
  EXPECT_FALSE(CanMapToRpdo(rwr));
  EXPECT_FALSE(CanMapToTpdo(rww));
  EXPECT_TRUE(CanMapToRpdo(rww));
  EXPECT_FALSE(CanMapToTpdo(rw_unmappable));
  EXPECT_FALSE(CanMapToRpdo(rw_unmappable));
}

TEST(OdTypes, EncodeOdNumber_Integer32Negative_LittleEndian) {
  std::array<uint8_t, 4> b{};
  EncodeOdNumber(OdDataType::kInteger32, -2, b.data());
  EXPECT_EQ(b, (std::array<uint8_t, 4>{0xFE, 0xFF, 0xFF, 0xFF}));
  EXPECT_EQ(DecodeOdNumber(OdDataType::kInteger32, b.data()), -2.0);
  EXPECT_EQ(DecodeOdNumber(OdDataType::kUnsigned32, b.data()), 4294967294.0);
}

TEST(OdTypes, EncodeOdNumber_Unsigned32Max_AllOnes) {
  std::array<uint8_t, 4> b{};
  EncodeOdNumber(OdDataType::kUnsigned32, 4294967295.0, b.data());
  EXPECT_EQ(b, (std::array<uint8_t, 4>{0xFF, 0xFF, 0xFF, 0xFF}));
}

TEST(OdTypes, EncodeOdNumber_Real32One_Ieee754) {
  std::array<uint8_t, 4> b{};
  EncodeOdNumber(OdDataType::kReal32, 1.0, b.data());
  EXPECT_EQ(b, (std::array<uint8_t, 4>{0x00, 0x00, 0x80, 0x3F}));
  EXPECT_EQ(DecodeOdNumber(OdDataType::kReal32, b.data()), 1.0);
}

TEST(OdTypes, DecodeOdNumber_Integer16AndInteger8_SignExtend) {
  const uint8_t b[] = {0x00, 0x80};
  EXPECT_EQ(DecodeOdNumber(OdDataType::kInteger16, b), -32768.0);
  EXPECT_EQ(DecodeOdNumber(OdDataType::kUnsigned16, b), 32768.0);
  const uint8_t c[] = {0xFF};
  EXPECT_EQ(DecodeOdNumber(OdDataType::kInteger8, c), -1.0);
  EXPECT_EQ(DecodeOdNumber(OdDataType::kUnsigned8, c), 255.0);
}

}  // namespace
}  // namespace tvs::protocol::canopen
