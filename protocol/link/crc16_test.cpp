#include "protocol/link/crc16.h"

#include <gtest/gtest.h>

namespace tvs::protocol::link {
namespace {

TEST(Crc16, CatalogueCheckValue_Is29B1) {
  const uint8_t text[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(Crc16(text, sizeof text), 0x29B1);
}

TEST(Crc16, EmptyInput_IsInitValue) { EXPECT_EQ(Crc16(nullptr, 0), 0xFFFF); }

TEST(Crc16, HelloRequestContent_MatchesHandComputedD8BC) {
  const uint8_t content[] = {0x01, 0x01, 0x01};
  EXPECT_EQ(Crc16(content, sizeof content), 0xD8BC);
}

TEST(Crc16, AppendedHighByteFirst_ResidueIsZero) {
  const uint8_t with_crc[] = {0x01, 0x01, 0x01, 0xD8, 0xBC};
  EXPECT_EQ(Crc16(with_crc, sizeof with_crc), 0x0000);
}

TEST(Crc16, Incremental_EqualsOneShot) {
  const uint8_t text[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  const uint16_t first = Crc16(text, 4);
  EXPECT_EQ(Crc16(text + 4, 5, first), 0x29B1);
}

}  // namespace
}  // namespace tvs::protocol::link
