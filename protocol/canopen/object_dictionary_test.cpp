#include "protocol/canopen/object_dictionary.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <string>

#include "protocol/result_matchers.h"

namespace tvs::protocol::canopen {
namespace {

using ::testing::ElementsAre;
using ::testing::IsEmpty;
using ::tvs::testing::IsError;
using ::tvs::testing::IsOk;
using ::tvs::testing::IsOkAndHolds;

constexpr OdEntry kCommPart[] = {
    {.index = 0x1000,
     .name = "Device type",
     .access = OdAccess::kConst,
     .default_value = 0x00020192},
    {.index = 0x1001,
     .name = "Error register",
     .type = OdDataType::kUnsigned8,
     .pdo_mappable = true},
    {.index = 0x1008,
     .name = "Manufacturer device name",
     .type = OdDataType::kVisibleString,
     .access = OdAccess::kConst,
     .default_string = "TVS LM629 gateway"},
    {.index = 0x1017,
     .name = "Producer heartbeat time",
     .type = OdDataType::kUnsigned16,
     .access = OdAccess::kRw},
    OdHighestSubIndex(0x1200, OdObjectType::kRecord, "SDO server parameter", 2),
    {.index = 0x1200,
     .sub = 1,
     .name = "COB-ID client to server",
     .object_type = OdObjectType::kRecord,
     .default_value = 0x600,
     .default_adds_node_id = true},
    {.index = 0x1200,
     .sub = 2,
     .name = "COB-ID server to client",
     .object_type = OdObjectType::kRecord,
     .default_value = 0x580,
     .default_adds_node_id = true},
};
static_assert(IsSortedByIndexAndSub(kCommPart));

// A second part, deliberately listed out of order: Build sorts.
constexpr OdEntry kDrivePart[] = {
    {.index = 0x6060,
     .name = "Modes of operation",
     .type = OdDataType::kInteger8,
     .access = OdAccess::kRww,
     .pdo_mappable = true,
     .low_limit = -6,
     .high_limit = 10},
    {.index = 0x2100,
     .name = "Write-only trigger",
     .type = OdDataType::kUnsigned16,
     .access = OdAccess::kWo},
    {.index = 0x2101, .name = "Enable flag", .type = OdDataType::kBoolean, .access = OdAccess::kRw},
    {.index = 0x2102,
     .name = "Gain",
     .type = OdDataType::kReal32,
     .access = OdAccess::kRw,
     .default_value = 1.5},
    {.index = 0x2103,
     .name = "Label",
     .type = OdDataType::kVisibleString,
     .access = OdAccess::kRw,
     .default_string = "abc",
     .capacity = 8},
    {.index = 0x607A,
     .name = "Target position",
     .type = OdDataType::kInteger32,
     .access = OdAccess::kRww,
     .pdo_mappable = true,
     .low_limit = -1000,
     .high_limit = 1000},
};

ObjectDictionary MakeOd(uint8_t node_id = 5) {
  auto od = ObjectDictionary::Build({kCommPart, kDrivePart}, node_id);
  EXPECT_THAT(od, IsOk());
  return std::move(od).value();
}

std::vector<uint8_t> Bytes(std::initializer_list<uint8_t> b) { return b; }

TEST(ObjectDictionary, Build_MergesPartsSorted) {
  ObjectDictionary od = MakeOd();
  std::vector<std::pair<uint16_t, uint8_t>> keys;
  for (const OdEntry& e : od.entries())
    keys.emplace_back(e.index, e.sub);
  EXPECT_THAT(keys,
              ElementsAre(std::pair<uint16_t, uint8_t>{0x1000, 0},
                          std::pair<uint16_t, uint8_t>{0x1001, 0},
                          std::pair<uint16_t, uint8_t>{0x1008, 0},
                          std::pair<uint16_t, uint8_t>{0x1017, 0},
                          std::pair<uint16_t, uint8_t>{0x1200, 0},
                          std::pair<uint16_t, uint8_t>{0x1200, 1},
                          std::pair<uint16_t, uint8_t>{0x1200, 2},
                          std::pair<uint16_t, uint8_t>{0x2100, 0},
                          std::pair<uint16_t, uint8_t>{0x2101, 0},
                          std::pair<uint16_t, uint8_t>{0x2102, 0},
                          std::pair<uint16_t, uint8_t>{0x2103, 0},
                          std::pair<uint16_t, uint8_t>{0x6060, 0},
                          std::pair<uint16_t, uint8_t>{0x607A, 0}));
}

TEST(ObjectDictionary, Build_DuplicateAcrossParts_ReportsDuplicate) {
  constexpr OdEntry kAgain[] = {
      {.index = 0x1017, .name = "again", .type = OdDataType::kUnsigned16}};
  auto od = ObjectDictionary::Build({kCommPart, kAgain});
  EXPECT_THAT(od, IsError(OdBuildProblem{OdBuildError::kDuplicate, 0x1017, 0}));
}

TEST(ObjectDictionary, Build_TableErrors_ReportEachProblem) {
  constexpr OdEntry kVarSub[] = {{.index = 0x2000, .sub = 1, .name = "x"}};
  EXPECT_THAT(ObjectDictionary::Build({kVarSub}),
              IsError(OdBuildProblem{OdBuildError::kVarWithSubIndex, 0x2000, 1}));

  constexpr OdEntry kNoSub0[] = {
      {.index = 0x2000, .sub = 1, .name = "x", .object_type = OdObjectType::kArray}};
  EXPECT_THAT(ObjectDictionary::Build({kNoSub0}),
              IsError(OdBuildProblem{OdBuildError::kMissingSubZero, 0x2000, 1}));

  constexpr OdEntry kHighest[] = {
      OdHighestSubIndex(0x2000, OdObjectType::kArray, "arr", 3),
      {.index = 0x2000, .sub = 1, .name = "x", .object_type = OdObjectType::kArray}};
  EXPECT_THAT(ObjectDictionary::Build({kHighest}),
              IsError(OdBuildProblem{OdBuildError::kHighestSubMismatch, 0x2000, 0}));

  constexpr OdEntry kSub0Type[] = {{.index = 0x2000,
                                    .name = "n",
                                    .object_type = OdObjectType::kRecord,
                                    .object_name = "rec",
                                    .type = OdDataType::kUnsigned16}};
  EXPECT_THAT(ObjectDictionary::Build({kSub0Type}),
              IsError(OdBuildProblem{OdBuildError::kSubZeroNotUnsigned8, 0x2000, 0}));

  constexpr OdEntry kMixed[] = {
      OdHighestSubIndex(0x2000, OdObjectType::kArray, "arr", 1),
      {.index = 0x2000, .sub = 1, .name = "x", .object_type = OdObjectType::kRecord}};
  EXPECT_THAT(ObjectDictionary::Build({kMixed}),
              IsError(OdBuildProblem{OdBuildError::kObjectTypeMismatch, 0x2000, 1}));

  constexpr OdEntry kNoName[] = {{.index = 0x2000}};
  EXPECT_THAT(ObjectDictionary::Build({kNoName}),
              IsError(OdBuildProblem{OdBuildError::kMissingName, 0x2000, 0}));

  constexpr OdEntry kInverted[] = {{.index = 0x2000, .name = "x", .low_limit = 5, .high_limit = 4}};
  EXPECT_THAT(ObjectDictionary::Build({kInverted}),
              IsError(OdBuildProblem{OdBuildError::kLimitsInverted, 0x2000, 0}));

  constexpr OdEntry kDefault[] = {
      {.index = 0x2000, .name = "x", .type = OdDataType::kUnsigned8, .default_value = 256}};
  EXPECT_THAT(ObjectDictionary::Build({kDefault}),
              IsError(OdBuildProblem{OdBuildError::kDefaultOutOfRange, 0x2000, 0}));

  constexpr OdEntry kStringLimits[] = {
      {.index = 0x2000, .name = "x", .type = OdDataType::kVisibleString, .high_limit = 1}};
  EXPECT_THAT(ObjectDictionary::Build({kStringLimits}),
              IsError(OdBuildProblem{OdBuildError::kLimitsOnNonNumeric, 0x2000, 0}));

  constexpr OdEntry kTooLong[] = {{.index = 0x2000,
                                   .name = "x",
                                   .type = OdDataType::kVisibleString,
                                   .default_string = "abcdef",
                                   .capacity = 3}};
  EXPECT_THAT(ObjectDictionary::Build({kTooLong}),
              IsError(OdBuildProblem{OdBuildError::kDefaultTooLong, 0x2000, 0}));
}

TEST(ObjectDictionary, Find_PresentAndAbsent) {
  ObjectDictionary od = MakeOd();
  ASSERT_NE(od.Find(0x1200, 2), nullptr);
  EXPECT_EQ(od.Find(0x1200, 2)->name, "COB-ID server to client");
  EXPECT_EQ(od.Find(0x1200, 3), nullptr);
  EXPECT_EQ(od.Find(0x1002, 0), nullptr);
  EXPECT_TRUE(od.HasIndex(0x1200));
  EXPECT_FALSE(od.HasIndex(0x1201));
}

TEST(ObjectDictionary, Read_Defaults_LittleEndian) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Read(0x1000, 0), IsOkAndHolds(ElementsAre(0x92, 0x01, 0x02, 0x00)));
  EXPECT_THAT(od.Read(0x1200, 0), IsOkAndHolds(ElementsAre(0x02)));
  EXPECT_THAT(od.Read(0x2102, 0), IsOkAndHolds(ElementsAre(0x00, 0x00, 0xC0, 0x3F)));
  EXPECT_THAT(od.Read(0x2103, 0), IsOkAndHolds(ElementsAre('a', 'b', 'c')));
}

TEST(ObjectDictionary, Read_NodeIdDefault_AddsNodeId) {
  ObjectDictionary od = MakeOd(5);
  EXPECT_THAT(od.Read(0x1200, 1), IsOkAndHolds(ElementsAre(0x05, 0x06, 0x00, 0x00)));
  EXPECT_EQ(od.Get<uint32_t>(0x1200, 2), 0x585u);
  od.RestoreDefaults(0x7F, 0x1000, 0x1FFF);
  EXPECT_EQ(od.Get<uint32_t>(0x1200, 2), 0x5FFu);
}

TEST(ObjectDictionary, Read_MissingIndex_NoObject) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Read(0x1002, 0), IsError(SdoAbort::kNoObject));
}

TEST(ObjectDictionary, Read_MissingSubIndex_NoSubIndex) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Read(0x1200, 3), IsError(SdoAbort::kNoSubIndex));
  EXPECT_THAT(od.Read(0x1000, 1), IsError(SdoAbort::kNoSubIndex));
}

TEST(ObjectDictionary, Read_WriteOnly_WriteOnlyAbort) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Read(0x2100, 0), IsError(SdoAbort::kWriteOnly));
}

TEST(ObjectDictionary, Write_ReadOnlyAndConst_ReadOnlyAbort) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Write(0x1001, 0, Bytes({0x00})), IsError(SdoAbort::kReadOnly));
  EXPECT_THAT(od.Write(0x1000, 0, Bytes({0, 0, 0, 0})), IsError(SdoAbort::kReadOnly));
  EXPECT_THAT(od.Write(0x1008, 0, Bytes({'x'})), IsError(SdoAbort::kReadOnly));
}

TEST(ObjectDictionary, Write_MissingObjectAndSub_Aborts) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Write(0x1002, 0, Bytes({0, 0, 0, 0})), IsError(SdoAbort::kNoObject));
  EXPECT_THAT(od.Write(0x1200, 7, Bytes({0, 0, 0, 0})), IsError(SdoAbort::kNoSubIndex));
}

TEST(ObjectDictionary, Write_FixedSizeWrongLength_TypeMismatch) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Write(0x1017, 0, Bytes({1, 2, 3})), IsError(SdoAbort::kTypeMismatch));
  EXPECT_THAT(od.Write(0x1017, 0, Bytes({1})), IsError(SdoAbort::kTypeMismatch));
  EXPECT_THAT(od.Write(0x1017, 0, Bytes({})), IsError(SdoAbort::kTypeMismatch));
  EXPECT_EQ(od.Get<uint16_t>(0x1017, 0), 0u);
}

TEST(ObjectDictionary, Write_Unsigned16_StoredLittleEndian) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Write(0x1017, 0, Bytes({0xE8, 0x03})), IsOk());
  EXPECT_EQ(od.Get<uint16_t>(0x1017, 0), 1000u);
  EXPECT_THAT(od.Read(0x1017, 0), IsOkAndHolds(ElementsAre(0xE8, 0x03)));
}

TEST(ObjectDictionary, Write_AboveHighLimit_ValueTooHigh) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Write(0x607A, 0, Bytes({0xE9, 0x03, 0x00, 0x00})),  // 1001
              IsError(SdoAbort::kValueTooHigh));
  EXPECT_THAT(od.Write(0x6060, 0, Bytes({11})), IsError(SdoAbort::kValueTooHigh));
}

TEST(ObjectDictionary, Write_BelowLowLimit_ValueTooLow) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Write(0x607A, 0, Bytes({0x17, 0xFC, 0xFF, 0xFF})),  // -1001
              IsError(SdoAbort::kValueTooLow));
  EXPECT_THAT(od.Write(0x6060, 0, Bytes({0xF9})), IsError(SdoAbort::kValueTooLow));  // -7
}

TEST(ObjectDictionary, Write_AtLimits_Accepted) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Write(0x607A, 0, Bytes({0x18, 0xFC, 0xFF, 0xFF})), IsOk());  // -1000
  EXPECT_EQ(od.Get<int32_t>(0x607A, 0), -1000);
  EXPECT_THAT(od.Write(0x6060, 0, Bytes({0xFA})), IsOk());  // -6
  EXPECT_EQ(od.Get<int8_t>(0x6060, 0), -6);
}

TEST(ObjectDictionary, Write_BooleanNotZeroOrOne_InvalidValue) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Write(0x2101, 0, Bytes({2})), IsError(SdoAbort::kInvalidValue));
  EXPECT_THAT(od.Write(0x2101, 0, Bytes({1})), IsOk());
  EXPECT_TRUE(od.Get<bool>(0x2101, 0));
}

TEST(ObjectDictionary, Write_Real32NaN_InvalidValue) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Write(0x2102, 0, Bytes({0x00, 0x00, 0xC0, 0x7F})),
              IsError(SdoAbort::kInvalidValue));
  EXPECT_THAT(od.Write(0x2102, 0, Bytes({0x00, 0x00, 0x00, 0x40})), IsOk());
  EXPECT_EQ(od.Get<float>(0x2102, 0), 2.0f);
}

TEST(ObjectDictionary, Write_StringShorterThanCapacity_TakesNewLength) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Write(0x2103, 0, Bytes({'h', 'i'})), IsOk());
  EXPECT_THAT(od.Read(0x2103, 0), IsOkAndHolds(ElementsAre('h', 'i')));
  EXPECT_THAT(od.Write(0x2103, 0, Bytes({})), IsOk());
  EXPECT_THAT(od.Read(0x2103, 0), IsOkAndHolds(IsEmpty()));
}

TEST(ObjectDictionary, Write_StringLongerThanCapacity_LengthTooHigh) {
  ObjectDictionary od = MakeOd();
  EXPECT_THAT(od.Write(0x2103, 0, Bytes({1, 2, 3, 4, 5, 6, 7, 8, 9})),
              IsError(SdoAbort::kLengthTooHigh));
  EXPECT_THAT(od.Read(0x2103, 0), IsOkAndHolds(ElementsAre('a', 'b', 'c')));
}

TEST(ObjectDictionary, WriteHook_Refuses_ValueUnchangedAndAbortReturned) {
  ObjectDictionary od = MakeOd();
  int calls = 0;
  od.SetWriteHook(
      0x607A, 0, [&](const OdEntry& e, std::span<const uint8_t> v) -> Result<void, SdoAbort> {
        ++calls;
        EXPECT_EQ(e.index, 0x607A);
        EXPECT_EQ(v.size(), 4u);
        return Unexpected(SdoAbort::kDeviceState);
      });
  EXPECT_THAT(od.Write(0x607A, 0, Bytes({0x64, 0, 0, 0})), IsError(SdoAbort::kDeviceState));
  EXPECT_EQ(od.Get<int32_t>(0x607A, 0), 0);
  EXPECT_EQ(calls, 1);
}

TEST(ObjectDictionary, WriteHook_NotCalledWhenRangeCheckFails) {
  ObjectDictionary od = MakeOd();
  int calls = 0;
  od.SetWriteHook(
      0x607A, 0, [&](const OdEntry&, std::span<const uint8_t>) -> Result<void, SdoAbort> {
        ++calls;
        return {};
      });
  EXPECT_THAT(od.Write(0x607A, 0, Bytes({0xE9, 0x03, 0, 0})), IsError(SdoAbort::kValueTooHigh));
  EXPECT_EQ(calls, 0);
  EXPECT_THAT(od.Write(0x607A, 0, Bytes({0x64, 0, 0, 0})), IsOk());
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(od.Get<int32_t>(0x607A, 0), 100);
}

TEST(ObjectDictionary, ReadHook_ReplacesValue) {
  ObjectDictionary od = MakeOd();
  od.SetReadHook(0x1001, 0, [](const OdEntry&, OdBytes& v) -> Result<void, SdoAbort> {
    v = {0x81};
    return {};
  });
  EXPECT_THAT(od.Read(0x1001, 0), IsOkAndHolds(ElementsAre(0x81)));
  EXPECT_EQ(od.Get<uint8_t>(0x1001, 0), 0u);  // the stored value is untouched
}

TEST(ObjectDictionary, ReadHook_StaleCache_Hardware) {
  ObjectDictionary od = MakeOd();
  od.SetReadHook(0x607A, 0, [](const OdEntry&, OdBytes&) -> Result<void, SdoAbort> {
    return Unexpected(SdoAbort::kHardware);
  });
  EXPECT_THAT(od.Read(0x607A, 0), IsError(SdoAbort::kHardware));
}

TEST(ObjectDictionary, ReadInto_SameAsRead_ReusesTheBuffer) {
  ObjectDictionary od = MakeOd();
  OdBytes buffer;
  buffer.reserve(64);
  const uint8_t* storage = buffer.data();
  ASSERT_THAT(od.ReadInto(0x2103, 0, buffer), IsOk());
  EXPECT_THAT(buffer, ElementsAre('a', 'b', 'c'));
  ASSERT_THAT(od.ReadInto(0x1000, 0, buffer), IsOk());
  EXPECT_THAT(buffer, ElementsAre(0x92, 0x01, 0x02, 0x00));
  EXPECT_EQ(buffer.data(), storage);  // no new allocation
  EXPECT_THAT(od.ReadInto(0x2100, 0, buffer), IsError(SdoAbort::kWriteOnly));
  EXPECT_THAT(od.ReadInto(0x1200, 3, buffer), IsError(SdoAbort::kNoSubIndex));
}

TEST(ObjectDictionary, ReadTo_CopiesIntoTheSpan_RunsTheReadHook) {
  ObjectDictionary od = MakeOd();
  std::array<uint8_t, 8> out{};
  EXPECT_THAT(od.ReadTo(*od.Find(0x1000, 0), out), IsOkAndHolds(4u));
  EXPECT_THAT(out, ElementsAre(0x92, 0x01, 0x02, 0x00, 0, 0, 0, 0));
  // A shorter span takes the first bytes; the value's length is still returned.
  std::array<uint8_t, 2> two{};
  EXPECT_THAT(od.ReadTo(*od.Find(0x1000, 0), two), IsOkAndHolds(4u));
  EXPECT_THAT(two, ElementsAre(0x92, 0x01));
  od.SetReadHook(0x1001, 0, [](const OdEntry&, OdBytes& v) -> Result<void, SdoAbort> {
    v = {0x81};
    return {};
  });
  out.fill(0);
  EXPECT_THAT(od.ReadTo(*od.Find(0x1001, 0), out), IsOkAndHolds(1u));
  EXPECT_EQ(out[0], 0x81);
  od.SetReadHook(0x607A, 0, [](const OdEntry&, OdBytes&) -> Result<void, SdoAbort> {
    return Unexpected(SdoAbort::kHardware);
  });
  EXPECT_THAT(od.ReadTo(*od.Find(0x607A, 0), out), IsError(SdoAbort::kHardware));
  EXPECT_THAT(od.ReadTo(*od.Find(0x2100, 0), out), IsError(SdoAbort::kWriteOnly));
}

TEST(ObjectDictionary, ApplicationWriteCount_ClientWritesFrom0x2000ThatReachTheHook) {
  ObjectDictionary od = MakeOd();
  EXPECT_EQ(od.application_write_count(), 0u);
  EXPECT_THAT(od.Write(0x607A, 0, Bytes({0x64, 0, 0, 0})), IsOk());
  EXPECT_EQ(od.application_write_count(), 1u);
  // Refused by the dictionary's own checks: not counted.
  EXPECT_THAT(od.Write(0x607A, 0, Bytes({0xE9, 0x03, 0, 0})), IsError(SdoAbort::kValueTooHigh));
  EXPECT_THAT(od.Write(0x2100, 0, Bytes({0, 0, 0})), IsError(SdoAbort::kTypeMismatch));
  EXPECT_EQ(od.application_write_count(), 1u);
  // The communication area (0x1000-0x1FFF) is not the application's.
  EXPECT_THAT(od.Write(0x1017, 0, Bytes({0x64, 0})), IsOk());
  EXPECT_EQ(od.application_write_count(), 1u);
  // Refused by the hook: the application saw it, so it counts.
  od.SetWriteHook(0x607A, 0, [](const OdEntry&, std::span<const uint8_t>) {
    return Result<void, SdoAbort>(Unexpected(SdoAbort::kDeviceState));
  });
  EXPECT_THAT(od.Write(0x607A, 0, Bytes({0x01, 0, 0, 0})), IsError(SdoAbort::kDeviceState));
  EXPECT_EQ(od.application_write_count(), 2u);
  od.Set<int32_t>(0x607A, 0, 5);
  EXPECT_EQ(od.application_write_count(), 2u);
}

TEST(ObjectDictionary, Lookup_EveryRowByItsKey) {
  ObjectDictionary od = MakeOd();
  for (const OdEntry& e : od.entries()) {
    EXPECT_EQ(od.Find(e.index, e.sub), &e) << e.index << ":" << int{e.sub};
    EXPECT_TRUE(od.HasIndex(e.index));
  }
  EXPECT_FALSE(od.HasIndex(0x0000));
  EXPECT_FALSE(od.HasIndex(0xFFFF));
  EXPECT_EQ(od.Find(0x1200, 0xFF), nullptr);
  EXPECT_THAT(od.Lookup(0x1201, 0), IsError(SdoAbort::kNoObject));
}

TEST(ObjectDictionary, LocalSet_BypassesAccessAndLimits) {
  ObjectDictionary od = MakeOd();
  od.Set<uint8_t>(0x1001, 0, 0x11);
  EXPECT_THAT(od.Read(0x1001, 0), IsOkAndHolds(ElementsAre(0x11)));
  const std::string name = "renamed";
  od.SetBytes(0x2103, 0, std::span(reinterpret_cast<const uint8_t*>(name.data()), name.size()));
  EXPECT_THAT(od.Read(0x2103, 0), IsOkAndHolds(ElementsAre('r', 'e', 'n', 'a', 'm', 'e', 'd')));
}

TEST(ObjectDictionary, RestoreDefaults_OnlyInRange) {
  ObjectDictionary od = MakeOd();
  ASSERT_THAT(od.Write(0x1017, 0, Bytes({0x10, 0x00})), IsOk());
  ASSERT_THAT(od.Write(0x607A, 0, Bytes({0x10, 0x00, 0, 0})), IsOk());
  od.RestoreDefaults(5, 0x1000, 0x1FFF);
  EXPECT_EQ(od.Get<uint16_t>(0x1017, 0), 0u);
  EXPECT_EQ(od.Get<int32_t>(0x607A, 0), 16);
  od.RestoreDefaults(5);
  EXPECT_EQ(od.Get<int32_t>(0x607A, 0), 0);
}

}  // namespace
}  // namespace tvs::protocol::canopen
