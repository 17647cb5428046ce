#include "protocol/canopen/store.h"

#include <gtest/gtest.h>

#include <string>

#include "protocol/result_matchers.h"

namespace tvs::protocol::canopen {
namespace {

using ::tvs::testing::IsError;
using ::tvs::testing::IsOkAndHolds;

std::string Hex(const std::vector<uint8_t>& bytes) {
  static const char* d = "0123456789ABCDEF";
  std::string s;
  for (uint8_t b : bytes) {
    s.push_back(d[b >> 4]);
    s.push_back(d[b & 15]);
  }
  return s;
}

TEST(Store, Signatures_AreSaveAndLoadInAscii) {
  EXPECT_EQ(kStoreSignature, 0x65766173u);    // 's' 'a' 'v' 'e'
  EXPECT_EQ(kRestoreSignature, 0x64616F6Cu);  // 'l' 'o' 'a' 'd'
}

TEST(Store, Crc32_CheckValue) {
  const std::string s = "123456789";
  EXPECT_EQ(StoreCrc32(std::span(reinterpret_cast<const uint8_t*>(s.data()), s.size())),
            0xCBF43926u);
}

TEST(Store, Serialize_OneRecord_GoldenBytes) {
  const std::vector<StoredRecord> records = {{0x1017, 0, {0xE8, 0x03}}};
  const std::vector<uint8_t> blob = SerializeStoredParameters(records);
  // magic "TVSP", version 1, count 1, length 6, record 1017/00 size 2 E803, CRC-32.
  // CRC-32 of the first 18 bytes computed independently with Python's zlib.crc32.
  EXPECT_EQ(Hex(blob), "54565350010001000600000017100002E803D9631B03");
}

TEST(Store, RoundTrip_ReturnsTheRecords) {
  const std::vector<StoredRecord> records = {
      {0x1017, 0, {0xE8, 0x03}}, {0x1A00, 1, {0x10, 0x00, 0x41, 0x60}}, {0x2000, 3, {}}};
  EXPECT_THAT(ParseStoredParameters(SerializeStoredParameters(records)), IsOkAndHolds(records));
}

TEST(Store, Parse_CorruptedOrForeignBlobs_ReturnSpecificErrors) {
  const std::vector<StoredRecord> records = {{0x1017, 0, {0xE8, 0x03}}};
  const std::vector<uint8_t> good = SerializeStoredParameters(records);

  EXPECT_THAT(ParseStoredParameters(std::span(good).first(10)), IsError(StoreError::kTooShort));
  auto foreign = good;
  foreign[0] = 'X';
  EXPECT_THAT(ParseStoredParameters(foreign), IsError(StoreError::kBadMagic));
  auto version = good;
  version[4] = 2;
  EXPECT_THAT(ParseStoredParameters(version), IsError(StoreError::kUnsupportedVersion));
  auto truncated = good;
  truncated.pop_back();
  EXPECT_THAT(ParseStoredParameters(truncated), IsError(StoreError::kBadLength));
  auto flipped = good;
  flipped[16] ^= 0x01;
  EXPECT_THAT(ParseStoredParameters(flipped), IsError(StoreError::kBadCrc));
}

TEST(Store, Parse_RecordPastEndWithValidCrc_ReturnsBadRecord) {
  // count 1, length 4: a record header announcing 5 value bytes that are not there; the CRC
  // (from Python's zlib.crc32) is right, so only the record check can catch it.
  const std::vector<uint8_t> blob = {0x54, 0x56, 0x53, 0x50, 0x01, 0x00, 0x01, 0x00, 0x04, 0x00,
                                     0x00, 0x00, 0x17, 0x10, 0x00, 0x05, 0x33, 0x37, 0xFF, 0x5F};
  EXPECT_THAT(ParseStoredParameters(blob), IsError(StoreError::kBadRecord));
}

}  // namespace
}  // namespace tvs::protocol::canopen
