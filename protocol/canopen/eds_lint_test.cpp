#include "protocol/canopen/eds_lint.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "protocol/canopen/eds.h"
#include "protocol/canopen/node.h"

namespace tvs::protocol::canopen {
namespace {

using ::testing::Contains;
using ::testing::ElementsAre;
using ::testing::IsEmpty;

constexpr auto kRec = OdObjectType::kRecord;

constexpr OdEntry kTable[] = {
    {.index = 0x1000, .name = "Device type", .default_value = 0x00020192},
    {.index = 0x1001, .name = "Error register", .type = OdDataType::kUnsigned8},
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
    {.index = 0x1018, .sub = 3, .name = "Revision number", .object_type = kRec},
    OdHighestSubIndex(0x1400, kRec, "RPDO1 communication parameter", 1),
    {.index = 0x1400,
     .sub = 1,
     .name = "COB-ID used by RPDO",
     .object_type = kRec,
     .access = OdAccess::kRw,
     .default_value = 0x80000200,
     .default_adds_node_id = true},
    {.index = 0x2100,
     .name = "Gain",
     .type = OdDataType::kReal32,
     .access = OdAccess::kRw,
     .default_value = 1.5,
     .low_limit = 0,
     .high_limit = 100},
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

constexpr std::string_view kComments[] = {"line one"};

std::string ValidEds() {
  return GenerateEds(EdsDeviceInfo{.file_name = "lint.eds",
                                   .description = "Lint test",
                                   .creation_time = "9:30AM",
                                   .creation_date = "01-31-2025",
                                   .created_by = "eds_lint_test",
                                   .vendor_name = "TVS",
                                   .product_name = "Test",
                                   .order_code = "T-1",
                                   .dummy_usage = 0xFC,
                                   .comments = kComments},
                     kTable);
}

// `text` with the first `from` replaced by `to`; fails the test if `from` is absent.
std::string Edit(std::string text, std::string_view from, std::string_view to) {
  const size_t pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << "no '" << from << "' in the EDS";
  if (pos != std::string::npos)
    text.replace(pos, from.size(), to);
  return text;
}

MATCHER_P3(Problem, issue, section, key, "") {
  *result_listener << ToString(arg);
  return arg.issue == issue && arg.section == section && arg.key == key;
}

void PrintProblems(const std::vector<EdsProblem>& problems) {
  for (const EdsProblem& p : problems)
    ADD_FAILURE() << ToString(p);
}

TEST(EdsLint, GeneratedEds_HasNoProblems) {
  const std::vector<EdsProblem> problems = LintEds(ValidEds());
  PrintProblems(problems);
  EXPECT_THAT(problems, IsEmpty());
}

TEST(EdsLint, CrlfLineEndings_Accepted) {
  std::string crlf;
  for (char c : ValidEds()) {
    if (c == '\n')
      crlf += '\r';
    crlf += c;
  }
  EXPECT_THAT(LintEds(crlf), IsEmpty());
}

TEST(EdsLint, CommentsAndBlankLines_Ignored) {
  const std::string eds = "; generated\n# also a comment\n\n" + ValidEds() + "\n; end\n";
  EXPECT_THAT(LintEds(eds), IsEmpty());
}

// The real communication objects (node.cpp, pdo.cpp) with their power-on defaults, the way
// `tvs-gatewayd --print-eds` is meant to produce docs/tvs-gateway.eds (eds.h).
TEST(EdsLint, NodeCommunicationObjects_GeneratedEdsHasNoProblems) {
  NodeCallbacks callbacks;
  callbacks.send = [](const CanFrame&) {};
  auto node = Node::Create(NodeConfig{}, std::move(callbacks));
  ASSERT_TRUE(node.has_value());
  (*node)->Start(TimePoint{});  // power-on: reset communication puts the PDO defaults in place
  const ObjectDictionary& od = (*node)->od();
  const std::string eds = GenerateEds(EdsDeviceInfo{.file_name = "tvs-gateway.eds",
                                                    .description = "TVS LM629 CiA 402 gateway",
                                                    .creation_time = "12:00PM",
                                                    .creation_date = "01-01-2025",
                                                    .created_by = "eds_lint_test",
                                                    .vendor_name = "TVS project",
                                                    .product_name = "TVS LM629 gateway",
                                                    .order_code = "TVS-GW",
                                                    .dummy_usage = 0xFC},
                                      od.entries(),
                                      DefaultOverridesFrom(od, (*node)->node_id()));
  const std::vector<EdsProblem> problems = LintEds(eds);
  PrintProblems(problems);
  EXPECT_THAT(problems, IsEmpty());
}

TEST(EdsLint, DuplicateKey_Reported) {
  const std::string eds = Edit(ValidEds(),
                               "ParameterName=Error register\n",
                               "ParameterName=Error register\nParameterName=Again\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kDuplicateKey, "1001", "ParameterName")));
}

TEST(EdsLint, DuplicateSection_Reported) {
  const std::string eds = ValidEds() + "\n[Comments]\nLines=0\n";
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kDuplicateSection, "Comments", "")));
}

TEST(EdsLint, SubNumberTooHigh_Reported) {
  const std::string eds = Edit(ValidEds(),
                               "ParameterName=Identity object\nObjectType=0x9\nSubNumber=0x4\n",
                               "ParameterName=Identity object\nObjectType=0x9\nSubNumber=0x5\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kSubNumberMismatch, "1018", "SubNumber")));
}

TEST(EdsLint, SubNumberAndCompactSubObj_Reported) {
  const std::string eds = Edit(ValidEds(), "SubNumber=0x4\n", "SubNumber=0x4\nCompactSubObj=3\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kSubNumberAndCompactSubObj, "1018", "SubNumber")));
}

TEST(EdsLint, BadObjectType_Reported) {
  const std::string eds = Edit(ValidEds(),
                               "ParameterName=Producer heartbeat time\nObjectType=0x7\n",
                               "ParameterName=Producer heartbeat time\nObjectType=0x6\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadObjectType, "1017", "ObjectType")));
}

TEST(EdsLint, SubIndexNotVar_Reported) {
  const std::string eds = Edit(ValidEds(),
                               "ParameterName=Vendor-ID\nObjectType=0x7\n",
                               "ParameterName=Vendor-ID\nObjectType=0x9\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kBadObjectType, "1018sub1", "ObjectType")));
}

TEST(EdsLint, UnknownDataType_Reported) {
  const std::string eds = Edit(ValidEds(),
                               "ObjectType=0x7\nDataType=0x0006\nAccessType=rw\nDefaultValue=1000",
                               "ObjectType=0x7\nDataType=0x0030\nAccessType=rw\nDefaultValue=1000");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadDataType, "1017", "DataType")));
}

TEST(EdsLint, BadAccessType_Reported) {
  const std::string eds = Edit(
      ValidEds(), "AccessType=rw\nDefaultValue=1000", "AccessType=readwrite\nDefaultValue=1000");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadAccessType, "1017", "AccessType")));
}

TEST(EdsLint, UppercaseAccessType_AcceptedLikeBothTools) {
  const std::string eds =
      Edit(ValidEds(), "AccessType=rw\nDefaultValue=1000", "AccessType=RW\nDefaultValue=1000");
  EXPECT_THAT(LintEds(eds), IsEmpty());
}

TEST(EdsLint, DefaultValueOutOfTypeRange_Reported) {
  const std::string eds = Edit(ValidEds(), "DefaultValue=1000\n", "DefaultValue=70000\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kBadDefaultValue, "1017", "DefaultValue")));
}

TEST(EdsLint, DefaultValueWithLeadingZero_Reported) {
  const std::string eds = Edit(ValidEds(), "DefaultValue=1000\n", "DefaultValue=0100\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kBadDefaultValue, "1017", "DefaultValue")));
}

TEST(EdsLint, DefaultValueNotANumber_Reported) {
  const std::string eds = Edit(ValidEds(), "DefaultValue=1000\n", "DefaultValue=1 s\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kBadDefaultValue, "1017", "DefaultValue")));
}

TEST(EdsLint, NegativeDefaultOnUnsigned_Reported) {
  const std::string eds = Edit(ValidEds(), "DefaultValue=1000\n", "DefaultValue=-1\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kBadDefaultValue, "1017", "DefaultValue")));
}

TEST(EdsLint, EmptyNumericDefault_Reported) {
  const std::string eds = Edit(ValidEds(), "DefaultValue=1000\n", "DefaultValue=\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kEmptyValue, "1017", "DefaultValue")));
}

TEST(EdsLint, HexDefaultOnUnsigned16_Accepted) {
  const std::string eds = Edit(ValidEds(), "DefaultValue=1000\n", "DefaultValue=0x03E8\n");
  EXPECT_THAT(LintEds(eds), IsEmpty());
}

TEST(EdsLint, TrailingNodeIdForm_Reported) {
  const std::string eds =
      Edit(ValidEds(), "DefaultValue=$NODEID+0x80000200\n", "DefaultValue=0x80000200+$NODEID\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kBadDefaultValue, "1400sub1", "DefaultValue")));
}

TEST(EdsLint, NodeIdOverflowingType_Reported) {
  const std::string eds =
      Edit(ValidEds(), "DefaultValue=$NODEID+0x80000200\n", "DefaultValue=$NODEID+0xFFFFFFF0\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kBadDefaultValue, "1400sub1", "DefaultValue")));
}

TEST(EdsLint, NodeIdOnReal_Reported) {
  const std::string eds = Edit(ValidEds(), "DefaultValue=1.5\n", "DefaultValue=$NODEID+1.5\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kBadDefaultValue, "2100", "DefaultValue")));
}

TEST(EdsLint, HexReal_Reported) {
  const std::string eds = Edit(ValidEds(), "DefaultValue=1.5\n", "DefaultValue=0x3FC00000\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kBadDefaultValue, "2100", "DefaultValue")));
}

TEST(EdsLint, PdoMappingTwo_Reported) {
  const std::string eds = Edit(ValidEds(),
                               "AccessType=rww\nDefaultValue=0\nPDOMapping=1\nLowLimit=-6",
                               "AccessType=rww\nDefaultValue=0\nPDOMapping=2\nLowLimit=-6");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadPdoMapping, "6060", "PDOMapping")));
}

TEST(EdsLint, LimitsInverted_Reported) {
  const std::string eds =
      Edit(ValidEds(), "LowLimit=-6\nHighLimit=10\n", "LowLimit=6\nHighLimit=-2\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kLimitsInverted, "6060", "LowLimit"),
                          Problem(EdsIssue::kDefaultOutOfRange, "6060", "DefaultValue")));
}

TEST(EdsLint, DefaultAboveHighLimit_Reported) {
  const std::string eds = Edit(ValidEds(), "DefaultValue=1.5\n", "DefaultValue=100.5\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kDefaultOutOfRange, "2100", "DefaultValue")));
}

TEST(EdsLint, LimitOutOfTypeRange_Reported) {
  const std::string eds = Edit(ValidEds(), "LowLimit=-6\n", "LowLimit=-129\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadLimit, "6060", "LowLimit")));
}

TEST(EdsLint, SubZeroNotUnsigned8_Reported) {
  const std::string eds = Edit(ValidEds(),
                               "[1018sub0]\nParameterName=Highest sub-index supported\n"
                               "ObjectType=0x7\nDataType=0x0005\n",
                               "[1018sub0]\nParameterName=Highest sub-index supported\n"
                               "ObjectType=0x7\nDataType=0x0006\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kSubZeroNotUnsigned8, "1018sub0", "DataType")));
}

TEST(EdsLint, MissingSubZero_Reported) {
  const std::string eds = Edit(ValidEds(), "[1400sub0]\n", "[1400sub2]\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kMissingSubZero, "1400", "")));
}

TEST(EdsLint, SupportedObjectsTooHigh_MissingEntryReported) {
  const std::string eds = Edit(ValidEds(), "SupportedObjects=3\n", "SupportedObjects=4\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kMissingListEntry, "MandatoryObjects", "4")));
}

TEST(EdsLint, SupportedObjectsTooLow_ExtraEntryReported) {
  const std::string eds =
      Edit(ValidEds(), "SupportedObjects=4\n1=0x1017", "SupportedObjects=3\n1=0x1017");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kObjectCountMismatch, "OptionalObjects", "4"),
                          Problem(EdsIssue::kSectionNotListed, "607A", "")));
}

TEST(EdsLint, ListedObjectWithoutSection_Reported) {
  const std::string eds = Edit(ValidEds(), "1=0x1017\n", "1=0x1019\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kListedWithoutSection, "OptionalObjects", "1"),
                          Problem(EdsIssue::kSectionNotListed, "1017", "")));
}

TEST(EdsLint, ObjectInWrongList_Reported) {
  const std::string eds = Edit(ValidEds(), "1=0x2100\n", "1=0x6060\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kWrongList, "ManufacturerObjects", "1"),
                          Problem(EdsIssue::kListedTwice, "ManufacturerObjects", "1"),
                          Problem(EdsIssue::kSectionNotListed, "2100", "")));
}

TEST(EdsLint, MandatoryObjectNotListed_Reported) {
  const std::string eds = Edit(ValidEds(),
                               "SupportedObjects=3\n1=0x1000\n2=0x1001\n3=0x1018\n",
                               "SupportedObjects=2\n1=0x1000\n2=0x1001\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kMissingMandatoryObject, "MandatoryObjects", ""),
                          Problem(EdsIssue::kSectionNotListed, "1018", "")));
}

TEST(EdsLint, SubBeforeParent_Reported) {
  std::string eds = Edit(ValidEds(),
                         "[1400]\nParameterName=RPDO1 communication parameter\nObjectType=0x9\n"
                         "SubNumber=0x2\n\n",
                         "");
  eds += "\n[1400]\nParameterName=RPDO1 communication parameter\nObjectType=0x9\nSubNumber=0x2\n";
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kSubBeforeParent, "1400sub0", ""),
                          Problem(EdsIssue::kSubBeforeParent, "1400sub1", "")));
}

TEST(EdsLint, SubWithoutParent_Reported) {
  const std::string eds =
      ValidEds() + "\n[1019sub0]\nParameterName=x\nDataType=0x0005\nAccessType=ro\n";
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kSubWithoutParent, "1019sub0", "")));
}

TEST(EdsLint, SubOfVar_Reported) {
  const std::string eds =
      ValidEds() + "\n[1017sub1]\nParameterName=x\nDataType=0x0005\nAccessType=ro\n";
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kSubOfVar, "1017sub1", "")));
}

TEST(EdsLint, LowercaseObjectSection_Reported) {
  const std::string eds = Edit(ValidEds(), "[607A]\n", "[607a]\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kListedWithoutSection, "OptionalObjects", "4"),
                          Problem(EdsIssue::kBadSectionName, "607a", "")));
}

TEST(EdsLint, SubSectionWithLeadingZero_Reported) {
  const std::string eds = Edit(ValidEds(), "[1018sub1]\n", "[1018sub01]\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kSubNumberMismatch, "1018", "SubNumber"),
                          Problem(EdsIssue::kBadSectionName, "1018sub01", "")));
}

TEST(EdsLint, MissingParameterNameInSub_Reported) {
  const std::string eds = Edit(ValidEds(), "ParameterName=Vendor-ID\n", "");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kMissingKey, "1018sub1", "ParameterName")));
}

TEST(EdsLint, MissingDataType_Reported) {
  const std::string eds = Edit(ValidEds(), "DataType=0x0006\n", "");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kMissingKey, "1017", "DataType")));
}

TEST(EdsLint, EmptyVendorNumber_Reported) {
  const std::string eds = Edit(ValidEds(), "VendorNumber=0x12345678\n", "VendorNumber=\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kEmptyValue, "DeviceInfo", "VendorNumber")));
}

TEST(EdsLint, VendorNumberDiffersFrom1018_Reported) {
  const std::string eds =
      Edit(ValidEds(), "VendorNumber=0x12345678\n", "VendorNumber=0x12345679\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kIdentityMismatch, "DeviceInfo", "VendorNumber")));
}

TEST(EdsLint, NrOfRxPdoWrong_Reported) {
  const std::string eds = Edit(ValidEds(), "NrOfRXPDO=1\n", "NrOfRXPDO=4\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kPdoCountMismatch, "DeviceInfo", "NrOfRXPDO")));
}

TEST(EdsLint, MissingGranularity_Reported) {
  const std::string eds = Edit(ValidEds(), "Granularity=8\n", "");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kMissingKey, "DeviceInfo", "Granularity")));
}

TEST(EdsLint, BaudRateNotBoolean_Reported) {
  const std::string eds = Edit(ValidEds(), "BaudRate_250=1\n", "BaudRate_250=yes\n");
  EXPECT_THAT(LintEds(eds),
              ElementsAre(Problem(EdsIssue::kBadValue, "DeviceInfo", "BaudRate_250")));
}

TEST(EdsLint, DummyUsageIncomplete_Reported) {
  const std::string eds = Edit(ValidEds(), "Dummy0004=1\n", "");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kMissingKey, "DummyUsage", "Dummy0004")));
}

TEST(EdsLint, DummyUsageHex_Reported) {
  const std::string eds = Edit(ValidEds(), "Dummy0004=1\n", "Dummy0004=0x1\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadValue, "DummyUsage", "Dummy0004")));
}

TEST(EdsLint, CommentsWithoutLines_Reported) {
  const std::string eds = Edit(ValidEds(), "Lines=1\n", "");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kMissingKey, "Comments", "Lines")));
}

TEST(EdsLint, CommentLineMissing_Reported) {
  const std::string eds = Edit(ValidEds(), "Line1=line one\n", "");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kMissingKey, "Comments", "Line1")));
}

TEST(EdsLint, MissingFileInfo_Reported) {
  std::string eds = ValidEds();
  eds.erase(0, eds.find("[DeviceInfo]"));
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kMissingSection, "FileInfo", "")));
}

TEST(EdsLint, BadCreationDate_Reported) {
  const std::string eds =
      Edit(ValidEds(), "CreationDate=01-31-2025\n", "CreationDate=2025-01-31\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadValue, "FileInfo", "CreationDate")));
}

TEST(EdsLint, BadCreationTime_Reported) {
  const std::string eds = Edit(ValidEds(), "CreationTime=9:30AM\n", "CreationTime=21:30\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadValue, "FileInfo", "CreationTime")));
}

TEST(EdsLint, WrongEdsVersion_Reported) {
  const std::string eds = Edit(ValidEds(), "EDSVersion=4.0\n", "EDSVersion=3.0\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadValue, "FileInfo", "EDSVersion")));
}

TEST(EdsLint, LineStartingWithBlanks_Reported) {
  const std::string eds = Edit(ValidEds(), "ParameterName=Gain\n", "ParameterName=Gain\n  more\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kSyntax, "2100", "")));
}

TEST(EdsLint, LineWithoutEquals_Reported) {
  const std::string eds = Edit(ValidEds(), "ParameterName=Gain\n", "ParameterName=Gain\nGain\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kSyntax, "2100", "")));
}

TEST(EdsLint, SemicolonInValue_Reported) {
  const std::string eds =
      Edit(ValidEds(), "ParameterName=Gain\n", "ParameterName=Gain ; PID proportional\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadCharacter, "2100", "ParameterName")));
}

TEST(EdsLint, NonAsciiInValue_Reported) {
  const std::string eds =
      Edit(ValidEds(), "ParameterName=Gain\n", "ParameterName=Gain (\xC2\xB5s)\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadCharacter, "2100", "ParameterName")));
}

TEST(EdsLint, QuotedValue_Reported) {
  const std::string eds = Edit(ValidEds(), "ParameterName=Gain\n", "ParameterName=\"Gain\"\n");
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kBadCharacter, "2100", "ParameterName")));
}

TEST(EdsLint, UnknownSection_Reported) {
  const std::string eds = ValidEds() + "\n[Extras]\nFoo=1\n";
  EXPECT_THAT(LintEds(eds), ElementsAre(Problem(EdsIssue::kUnknownSection, "Extras", "")));
}

TEST(EdsLint, ToString_NamesLineSectionKeyAndIssue) {
  const EdsProblem p{.issue = EdsIssue::kSubNumberMismatch,
                     .section = "1018",
                     .key = "SubNumber",
                     .detail = "SubNumber=0x5 but 4 sub-index sections",
                     .line = 12};
  EXPECT_EQ(ToString(p),
            "line 12: [1018] SubNumber: kSubNumberMismatch: SubNumber=0x5 but 4 sub-index "
            "sections");
}

}  // namespace
}  // namespace tvs::protocol::canopen
