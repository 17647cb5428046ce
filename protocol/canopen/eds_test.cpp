#include "protocol/canopen/eds.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "protocol/result_matchers.h"

namespace tvs::protocol::canopen {
namespace {

constexpr auto kRec = OdObjectType::kRecord;

// A small table touching every formatting rule: VAR, RECORD, string, node-ID relative
// COB-IDs, REAL32, OCTET_STRING, signed limits, one RPDO communication record.
constexpr OdEntry kTable[] = {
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
     .default_string = "TVS gateway"},
    {.index = 0x1017,
     .name = "Producer heartbeat time",
     .type = OdDataType::kUnsigned16,
     .access = OdAccess::kRw,
     .default_value = 1000},
    OdHighestSubIndex(0x1018, kRec, "Identity object", 3),
    {.index = 0x1018,
     .sub = 1,
     .name = "Vendor-ID",
     .object_type = kRec,
     .default_value = 0x12345678},
    {.index = 0x1018,
     .sub = 2,
     .name = "Product code",
     .object_type = kRec,
     .default_value = 0x629},
    {.index = 0x1018,
     .sub = 3,
     .name = "Revision number",
     .object_type = kRec,
     .default_value = 0x00010000},
    OdHighestSubIndex(0x1200, kRec, "SDO server parameter", 2),
    {.index = 0x1200,
     .sub = 1,
     .name = "COB-ID client to server",
     .object_type = kRec,
     .default_value = 0x600,
     .default_adds_node_id = true},
    {.index = 0x1200,
     .sub = 2,
     .name = "COB-ID server to client",
     .object_type = kRec,
     .default_value = 0x580,
     .default_adds_node_id = true},
    OdHighestSubIndex(0x1400, kRec, "RPDO1 communication parameter", 2),
    {.index = 0x1400,
     .sub = 1,
     .name = "COB-ID used by RPDO",
     .object_type = kRec,
     .access = OdAccess::kRw,
     .default_value = 0x80000200,
     .default_adds_node_id = true},
    {.index = 0x1400,
     .sub = 2,
     .name = "Transmission type",
     .object_type = kRec,
     .type = OdDataType::kUnsigned8,
     .access = OdAccess::kRw,
     .default_value = 255},
    {.index = 0x2100,
     .name = "Gain",
     .type = OdDataType::kReal32,
     .access = OdAccess::kRw,
     .default_value = 1.5},
    {.index = 0x2101,
     .name = "Raw bytes",
     .type = OdDataType::kOctetString,
     .access = OdAccess::kRw,
     .default_string = "AB",
     .capacity = 4},
    {.index = 0x6060,
     .name = "Modes of operation",
     .type = OdDataType::kInteger8,
     .access = OdAccess::kRww,
     .pdo_mappable = true,
     .low_limit = -6,
     .high_limit = 10},
    {.index = 0x607A,
     .name = "Target position",
     .type = OdDataType::kInteger32,
     .access = OdAccess::kRww,
     .pdo_mappable = true},
};

constexpr std::string_view kComments[] = {"Generated from the object dictionary table."};

EdsDeviceInfo TestInfo() {
  return EdsDeviceInfo{.file_name = "test.eds",
                       .file_version = 2,
                       .file_revision = 3,
                       .description = "Test device",
                       .creation_time = "09:30AM",
                       .creation_date = "01-31-2025",
                       .created_by = "eds_test",
                       .vendor_name = "TVS project",
                       .product_name = "TVS LM629 gateway",
                       .order_code = "TVS-GW-1",
                       .dummy_usage = 0xFC,
                       .comments = kComments};
}

// The exact EDS for kTable and TestInfo(). Reviewed by hand against CiA 306 and the
// parser requirements in docs/canopen.md ("EDS choices"); LintEds accepts it (eds_lint_test.cpp).
constexpr std::string_view kGolden = R"eds([FileInfo]
FileName=test.eds
FileVersion=2
FileRevision=3
EDSVersion=4.0
Description=Test device
CreationTime=09:30AM
CreationDate=01-31-2025
CreatedBy=eds_test

[DeviceInfo]
VendorName=TVS project
VendorNumber=0x12345678
ProductName=TVS LM629 gateway
ProductNumber=0x00000629
RevisionNumber=0x00010000
OrderCode=TVS-GW-1
BaudRate_10=0
BaudRate_20=0
BaudRate_50=0
BaudRate_125=1
BaudRate_250=1
BaudRate_500=1
BaudRate_800=0
BaudRate_1000=1
SimpleBootUpMaster=0
SimpleBootUpSlave=1
Granularity=8
DynamicChannelsSupported=0
CompactPDO=0
GroupMessaging=0
NrOfRXPDO=1
NrOfTXPDO=0
LSS_Supported=0

[DummyUsage]
Dummy0001=0
Dummy0002=1
Dummy0003=1
Dummy0004=1
Dummy0005=1
Dummy0006=1
Dummy0007=1

[Comments]
Lines=1
Line1=Generated from the object dictionary table.

[MandatoryObjects]
SupportedObjects=3
1=0x1000
2=0x1001
3=0x1018

[1000]
ParameterName=Device type
ObjectType=0x7
DataType=0x0007
AccessType=const
DefaultValue=0x00020192
PDOMapping=0

[1001]
ParameterName=Error register
ObjectType=0x7
DataType=0x0005
AccessType=ro
DefaultValue=0
PDOMapping=1

[1018]
ParameterName=Identity object
ObjectType=0x9
SubNumber=0x4

[1018sub0]
ParameterName=Highest sub-index supported
ObjectType=0x7
DataType=0x0005
AccessType=ro
DefaultValue=3
PDOMapping=0

[1018sub1]
ParameterName=Vendor-ID
ObjectType=0x7
DataType=0x0007
AccessType=ro
DefaultValue=0x12345678
PDOMapping=0

[1018sub2]
ParameterName=Product code
ObjectType=0x7
DataType=0x0007
AccessType=ro
DefaultValue=0x00000629
PDOMapping=0

[1018sub3]
ParameterName=Revision number
ObjectType=0x7
DataType=0x0007
AccessType=ro
DefaultValue=0x00010000
PDOMapping=0

[OptionalObjects]
SupportedObjects=6
1=0x1008
2=0x1017
3=0x1200
4=0x1400
5=0x6060
6=0x607A

[1008]
ParameterName=Manufacturer device name
ObjectType=0x7
DataType=0x0009
AccessType=const
DefaultValue=TVS gateway
PDOMapping=0

[1017]
ParameterName=Producer heartbeat time
ObjectType=0x7
DataType=0x0006
AccessType=rw
DefaultValue=1000
PDOMapping=0

[1200]
ParameterName=SDO server parameter
ObjectType=0x9
SubNumber=0x3

[1200sub0]
ParameterName=Highest sub-index supported
ObjectType=0x7
DataType=0x0005
AccessType=ro
DefaultValue=2
PDOMapping=0

[1200sub1]
ParameterName=COB-ID client to server
ObjectType=0x7
DataType=0x0007
AccessType=ro
DefaultValue=$NODEID+0x00000600
PDOMapping=0

[1200sub2]
ParameterName=COB-ID server to client
ObjectType=0x7
DataType=0x0007
AccessType=ro
DefaultValue=$NODEID+0x00000580
PDOMapping=0

[1400]
ParameterName=RPDO1 communication parameter
ObjectType=0x9
SubNumber=0x3

[1400sub0]
ParameterName=Highest sub-index supported
ObjectType=0x7
DataType=0x0005
AccessType=ro
DefaultValue=2
PDOMapping=0

[1400sub1]
ParameterName=COB-ID used by RPDO
ObjectType=0x7
DataType=0x0007
AccessType=rw
DefaultValue=$NODEID+0x80000200
PDOMapping=0

[1400sub2]
ParameterName=Transmission type
ObjectType=0x7
DataType=0x0005
AccessType=rw
DefaultValue=255
PDOMapping=0

[6060]
ParameterName=Modes of operation
ObjectType=0x7
DataType=0x0002
AccessType=rww
DefaultValue=0
PDOMapping=1
LowLimit=-6
HighLimit=10

[607A]
ParameterName=Target position
ObjectType=0x7
DataType=0x0004
AccessType=rww
DefaultValue=0
PDOMapping=1

[ManufacturerObjects]
SupportedObjects=2
1=0x2100
2=0x2101

[2100]
ParameterName=Gain
ObjectType=0x7
DataType=0x0008
AccessType=rw
DefaultValue=1.5
PDOMapping=0

[2101]
ParameterName=Raw bytes
ObjectType=0x7
DataType=0x000A
AccessType=rw
DefaultValue=4142
PDOMapping=0
)eds";

TEST(Eds, GenerateEds_SmallTable_MatchesGolden) {
  EXPECT_EQ(GenerateEds(TestInfo(), kTable), kGolden);
}

TEST(Eds, GenerateEds_RowsInAnyOrder_SameOutput) {
  std::vector<OdEntry> reversed(std::begin(kTable), std::end(kTable));
  std::reverse(reversed.begin(), reversed.end());
  EXPECT_EQ(GenerateEds(TestInfo(), reversed), kGolden);
}

TEST(Eds, GenerateEds_SameInput_SameBytes) {
  EXPECT_EQ(GenerateEds(TestInfo(), kTable), GenerateEds(TestInfo(), kTable));
}

TEST(Eds, GenerateEds_LfLineEndings_EndsWithNewline) {
  const std::string eds = GenerateEds(TestInfo(), kTable);
  EXPECT_EQ(eds.find('\r'), std::string::npos);
  EXPECT_EQ(eds.back(), '\n');
  EXPECT_EQ(eds.find(" \n"), std::string::npos);
}

TEST(Eds, GenerateEds_Override_ReplacesDefaultAndKeepsNodeIdForm) {
  const EdsDefaultOverride overrides[] = {{.index = 0x1400, .sub = 1, .value = 0x200},
                                          {.index = 0x1017, .sub = 0, .value = 250}};
  const std::string eds = GenerateEds(TestInfo(), kTable, overrides);
  EXPECT_THAT(eds,
              ::testing::HasSubstr("[1400sub1]\nParameterName=COB-ID used by RPDO\n"
                                   "ObjectType=0x7\nDataType=0x0007\nAccessType=rw\n"
                                   "DefaultValue=$NODEID+0x00000200\n"));
  EXPECT_THAT(eds, ::testing::HasSubstr("AccessType=rw\nDefaultValue=250\nPDOMapping=0\n"));
  EXPECT_THAT(eds, ::testing::Not(::testing::HasSubstr("DefaultValue=1000\n")));
}

TEST(Eds, GenerateEds_IdentityOverride_AlsoChangesDeviceInfo) {
  const EdsDefaultOverride overrides[] = {{.index = 0x1018, .sub = 2, .value = 0x77}};
  const std::string eds = GenerateEds(TestInfo(), kTable, overrides);
  EXPECT_THAT(eds, ::testing::HasSubstr("ProductNumber=0x00000077\n"));
  EXPECT_THAT(eds,
              ::testing::HasSubstr("[1018sub2]\nParameterName=Product code\n"
                                   "ObjectType=0x7\nDataType=0x0007\nAccessType=ro\n"
                                   "DefaultValue=0x00000077\n"));
}

TEST(Eds, GenerateEds_NoIdentityRowsNoComments_KeysAndSectionLeftOut) {
  constexpr OdEntry kOnlyHeartbeat[] = {
      {.index = 0x1017, .name = "Producer heartbeat time", .type = OdDataType::kUnsigned16}};
  EdsDeviceInfo info = TestInfo();
  info.comments = {};
  const std::string eds = GenerateEds(info, kOnlyHeartbeat);
  EXPECT_THAT(eds,
              ::testing::HasSubstr("[DeviceInfo]\nVendorName=TVS project\n"
                                   "ProductName=TVS LM629 gateway\nOrderCode=TVS-GW-1\n"));
  EXPECT_THAT(eds, ::testing::Not(::testing::HasSubstr("[Comments]")));
  EXPECT_THAT(eds, ::testing::HasSubstr("[MandatoryObjects]\nSupportedObjects=0\n\n"));
  EXPECT_THAT(eds, ::testing::EndsWith("[ManufacturerObjects]\nSupportedObjects=0\n"));
}

TEST(Eds, GenerateEds_ArrayAndEmptyDomain_ArrayTypeAndNoDefault) {
  constexpr OdEntry kRows[] = {
      OdHighestSubIndex(0x1016, OdObjectType::kArray, "Consumer heartbeat time", 1),
      {.index = 0x1016,
       .sub = 1,
       .name = "Consumer heartbeat time",
       .object_type = OdObjectType::kArray,
       .access = OdAccess::kRw},
      {.index = 0x2200, .name = "Blob", .type = OdDataType::kDomain, .access = OdAccess::kRw},
  };
  const std::string eds = GenerateEds(TestInfo(), kRows);
  EXPECT_THAT(eds,
              ::testing::HasSubstr("[1016]\nParameterName=Consumer heartbeat time\n"
                                   "ObjectType=0x8\nSubNumber=0x2\n"));
  EXPECT_THAT(eds,
              ::testing::EndsWith("[2200]\nParameterName=Blob\nObjectType=0x7\n"
                                  "DataType=0x000F\nAccessType=rw\nPDOMapping=0\n"));
}

TEST(Eds, FormatEdsNumber_EachTypeRule) {
  EXPECT_EQ(FormatEdsNumber(OdDataType::kUnsigned32, 0x600), "0x00000600");
  EXPECT_EQ(FormatEdsNumber(OdDataType::kUnsigned32, 4294967295.0), "0xFFFFFFFF");
  EXPECT_EQ(FormatEdsNumber(OdDataType::kUnsigned16, 1000), "1000");
  EXPECT_EQ(FormatEdsNumber(OdDataType::kUnsigned8, 0), "0");
  EXPECT_EQ(FormatEdsNumber(OdDataType::kBoolean, 1), "1");
  EXPECT_EQ(FormatEdsNumber(OdDataType::kInteger8, -6), "-6");
  EXPECT_EQ(FormatEdsNumber(OdDataType::kInteger32, -2147483648.0), "-2147483648");
  EXPECT_EQ(FormatEdsNumber(OdDataType::kReal32, 1.5), "1.5");
  EXPECT_EQ(FormatEdsNumber(OdDataType::kReal32, 0.1), "0.1");
  EXPECT_EQ(FormatEdsNumber(OdDataType::kReal32, -250000), "-250000");
}

TEST(Eds, FormatEdsDefault_NodeIdAndStrings) {
  const OdEntry cob{.index = 0x1014, .default_value = 0x80, .default_adds_node_id = true};
  EXPECT_EQ(FormatEdsDefault(cob, 0x80), "$NODEID+0x00000080");
  const OdEntry name{.index = 0x1008, .type = OdDataType::kVisibleString, .default_string = "x y"};
  EXPECT_EQ(FormatEdsDefault(name, 0), "x y");
  const OdEntry octets{
      .index = 0x2000, .type = OdDataType::kOctetString, .default_string = "\x01\xAB\xff"};
  EXPECT_EQ(FormatEdsDefault(octets, 0), "01ABFF");
}

TEST(Eds, SectionNames_UppercaseHexWithoutLeadingZerosInSub) {
  EXPECT_EQ(EdsObjectSection(0x607A), "607A");
  EXPECT_EQ(EdsSubSection(0x1A00, 1), "1A00sub1");
  EXPECT_EQ(EdsSubSection(0x1003, 10), "1003subA");
  EXPECT_EQ(EdsSubSection(0x1003, 0), "1003sub0");
  EXPECT_EQ(EdsSubSection(0x2000, 0xFE), "2000subFE");
}

TEST(Eds, DefaultOverridesFrom_ChangedValues_ReportedWithoutNodeId) {
  auto od = ObjectDictionary::Build({std::span<const OdEntry>(kTable)}, /*node_id=*/5);
  ASSERT_THAT(od, ::tvs::testing::IsOk());
  EXPECT_TRUE(DefaultOverridesFrom(*od, 5).empty());
  od->Set<uint32_t>(0x1400, 1, 0x205);  // valid RPDO1 on 0x200 + node 5
  od->Set<uint16_t>(0x1017, 0, 100);
  od->Set<float>(0x2100, 0, 2.25f);
  const std::vector<EdsDefaultOverride> got = DefaultOverridesFrom(*od, 5);
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[0].index, 0x1017);
  EXPECT_EQ(got[0].value, 100);
  EXPECT_EQ(got[1].index, 0x1400);
  EXPECT_EQ(got[1].sub, 1);
  EXPECT_EQ(got[1].value, 0x200);
  EXPECT_EQ(got[2].index, 0x2100);
  EXPECT_EQ(got[2].value, 2.25);
}

TEST(Eds, DefaultOverridesFrom_ReadHook_ValueAsMasterReadsIt) {
  auto od = ObjectDictionary::Build({std::span<const OdEntry>(kTable)}, /*node_id=*/1);
  ASSERT_THAT(od, ::tvs::testing::IsOk());
  od->SetReadHook(0x1018, 0, [](const OdEntry&, OdBytes& v) -> Result<void, SdoAbort> {
    v = {0};  // e.g. an error counter served live
    return {};
  });
  od->SetReadHook(0x1017, 0, [](const OdEntry&, OdBytes&) -> Result<void, SdoAbort> {
    return Unexpected(SdoAbort::kHardware);  // refused: the stored value counts
  });
  const std::vector<EdsDefaultOverride> got = DefaultOverridesFrom(*od, 1);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].index, 0x1018);
  EXPECT_EQ(got[0].sub, 0);
  EXPECT_EQ(got[0].value, 0);
}

}  // namespace
}  // namespace tvs::protocol::canopen
