#include "protocol/canopen/sdo_server.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

#include "protocol/result_matchers.h"

namespace tvs::protocol::canopen {
namespace {

using std::chrono::milliseconds;
using ::testing::ElementsAre;
using ::testing::ElementsAreArray;
using ::testing::IsEmpty;

constexpr OdEntry kTable[] = {
    {.index = 0x1000,
     .name = "Device type",
     .access = OdAccess::kConst,
     .default_value = 0x00020192},
    {.index = 0x1001,
     .name = "Error register",
     .type = OdDataType::kUnsigned8,
     .default_value = 0x81},
    {.index = 0x1008,
     .name = "Manufacturer device name",
     .type = OdDataType::kVisibleString,
     .access = OdAccess::kConst,
     .default_string = "TVS LM629 gateway v1"},  // 20 characters
    {.index = 0x1017,
     .name = "Producer heartbeat time",
     .type = OdDataType::kUnsigned16,
     .access = OdAccess::kRw},
    {.index = 0x2000,
     .name = "Label",
     .type = OdDataType::kVisibleString,
     .access = OdAccess::kRw,
     .capacity = 32},
    {.index = 0x2001,
     .name = "Blob",
     .type = OdDataType::kDomain,
     .access = OdAccess::kRw,
     .capacity = 200},
    {.index = 0x2002, .name = "Trigger", .type = OdDataType::kUnsigned16, .access = OdAccess::kWo},
    {.index = 0x2003, .name = "Flag", .type = OdDataType::kBoolean, .access = OdAccess::kRw},
    {.index = 0x2004,
     .name = "Empty",
     .type = OdDataType::kVisibleString,
     .access = OdAccess::kRw,
     .capacity = 4},
    {.index = 0x6060,
     .name = "Modes of operation",
     .type = OdDataType::kInteger8,
     .access = OdAccess::kRw,
     .low_limit = -6,
     .high_limit = 10},
    {.index = 0x6064, .name = "Position actual value", .type = OdDataType::kInteger32},
    {.index = 0x607A,
     .name = "Target position",
     .type = OdDataType::kInteger32,
     .access = OdAccess::kRww},
};

TimePoint At(int ms) { return TimePoint{} + milliseconds(ms); }

class SdoServerTest : public ::testing::Test {
 protected:
  SdoServerTest() : SdoServerTest(SdoServerConfig{}) {}
  explicit SdoServerTest(SdoServerConfig config)
      : od_(ObjectDictionary::Build({kTable}).value()),
        server_(od_, config, [this](const CanFrame& f) { sent_.push_back(ToString(f)); }) {}

  /// Feeds `text` at time `ms` and returns what the server sent in answer.
  std::vector<std::string> Send(std::string_view text, int ms = 0) {
    sent_.clear();
    auto frame = ParseCanFrame(text);
    EXPECT_TRUE(frame.has_value()) << text;
    EXPECT_TRUE(server_.OnFrame(frame.value(), At(ms))) << text;
    return sent_;
  }
  std::vector<std::string> Tick(int ms) {
    sent_.clear();
    server_.Tick(At(ms));
    return sent_;
  }
  std::string Label(uint16_t index) {
    auto b = od_.GetBytes(index, 0);
    return std::string(b.begin(), b.end());
  }

  ObjectDictionary od_;
  std::vector<std::string> sent_;
  SdoServer server_;
};

class SdoServerSmallBlockTest : public SdoServerTest {
 protected:
  SdoServerSmallBlockTest() : SdoServerTest(SdoServerConfig{.block_size = 2}) {}
};

// ---- Expedited --------------------------------------------------------------------------

TEST_F(SdoServerTest, ExpeditedUpload_FourBytes_ReturnsValue) {
  EXPECT_THAT(Send("601#4000100000000000"), ElementsAre("581#4300100092010200"));
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, ExpeditedUpload_OneByte_Returns4F) {
  EXPECT_THAT(Send("601#4001100000000000"), ElementsAre("581#4F01100081000000"));
}

TEST_F(SdoServerTest, ExpeditedDownload_TwoBytes_StoresValue) {
  EXPECT_THAT(Send("601#2B171000E8030000"), ElementsAre("581#6017100000000000"));
  EXPECT_EQ(od_.Get<uint16_t>(0x1017, 0), 1000u);
}

TEST_F(SdoServerTest, ExpeditedDownload_SizeNotIndicated_TakesObjectSize) {
  EXPECT_THAT(Send("601#22171000F4010000"), ElementsAre("581#6017100000000000"));
  EXPECT_EQ(od_.Get<uint16_t>(0x1017, 0), 500u);
}

TEST_F(SdoServerTest, ExpeditedDownload_StringWithoutSize_StopsAtNul) {
  EXPECT_THAT(Send("601#2200200041420000"), ElementsAre("581#6000200000000000"));
  EXPECT_EQ(Label(0x2000), "AB");
}

TEST_F(SdoServerTest, ExpeditedDownload_NegativeInteger8_Stored) {
  EXPECT_THAT(Send("601#2F606000FA000000"), ElementsAre("581#6060600000000000"));
  EXPECT_EQ(od_.Get<int8_t>(0x6060, 0), -6);
}

// ---- Abort paths of the object dictionary -----------------------------------------------

TEST_F(SdoServerTest, Upload_MissingObject_AbortsNoObject) {
  EXPECT_THAT(Send("601#4002100000000000"), ElementsAre("581#8002100000000206"));
}

TEST_F(SdoServerTest, Upload_MissingSubIndex_AbortsNoSubIndex) {
  EXPECT_THAT(Send("601#4000100100000000"), ElementsAre("581#8000100111000906"));
}

TEST_F(SdoServerTest, Upload_WriteOnly_AbortsWriteOnly) {
  EXPECT_THAT(Send("601#4002200000000000"), ElementsAre("581#8002200001000106"));
}

TEST_F(SdoServerTest, Download_MissingObjectAndSub_Abort) {
  EXPECT_THAT(Send("601#2B021000E8030000"), ElementsAre("581#8002100000000206"));
  EXPECT_THAT(Send("601#2B171002E8030000"), ElementsAre("581#8017100211000906"));
}

TEST_F(SdoServerTest, Download_ReadOnlyAndConst_AbortsReadOnly) {
  EXPECT_THAT(Send("601#2F01100000000000"), ElementsAre("581#8001100002000106"));
  EXPECT_THAT(Send("601#2300100000000000"), ElementsAre("581#8000100002000106"));
}

TEST_F(SdoServerTest, Download_FourBytesIntoUnsigned16_AbortsTypeMismatch) {
  EXPECT_THAT(Send("601#23171000E8030000"), ElementsAre("581#8017100010000706"));
  EXPECT_EQ(od_.Get<uint16_t>(0x1017, 0), 0u);
}

TEST_F(SdoServerTest, Download_OneByteIntoUnsigned16_AbortsTypeMismatch) {
  EXPECT_THAT(Send("601#2F171000E8000000"), ElementsAre("581#8017100010000706"));
}

TEST_F(SdoServerTest, Download_SegmentedSizeMismatch_AbortsTypeMismatch) {
  EXPECT_THAT(Send("601#210020000A000000"), ElementsAre("581#6000200000000000"));
  // 3 bytes arrive where 10 were announced.
  EXPECT_THAT(Send("601#0941424300000000"), ElementsAre("581#8000200010000706"));
  EXPECT_EQ(Label(0x2000), "");
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, Download_SegmentedAnnouncedTooLong_AbortsLengthTooHigh) {
  EXPECT_THAT(Send("601#2100200021000000"), ElementsAre("581#8000200012000706"));  // 33 > 32
}

TEST_F(SdoServerTest, Download_SegmentedDataExceedsCapacity_AbortsLengthTooHigh) {
  EXPECT_THAT(Send("601#2000200000000000"), ElementsAre("581#6000200000000000"));  // no size
  bool toggle = false;
  for (int i = 0; i < 4; ++i) {  // 28 bytes: fine
    EXPECT_THAT(Send(toggle ? "601#1041414141414141" : "601#0041414141414141"),
                ElementsAre(toggle ? "581#3000000000000000" : "581#2000000000000000"));
    toggle = !toggle;
  }
  EXPECT_THAT(Send("601#0041414141414141"), ElementsAre("581#8000200012000706"));  // 35 > 32
}

TEST_F(SdoServerTest, Download_AboveHighLimit_AbortsValueTooHigh) {
  EXPECT_THAT(Send("601#2F6060000B000000"), ElementsAre("581#8060600031000906"));
}

TEST_F(SdoServerTest, Download_BelowLowLimit_AbortsValueTooLow) {
  EXPECT_THAT(Send("601#2F606000F9000000"), ElementsAre("581#8060600032000906"));
}

TEST_F(SdoServerTest, Download_BooleanTwo_AbortsInvalidValue) {
  EXPECT_THAT(Send("601#2F03200002000000"), ElementsAre("581#8003200030000906"));
}

TEST_F(SdoServerTest, Download_HookRefusesInDeviceState_AbortsDeviceState) {
  od_.SetWriteHook(
      0x607A, 0, [](const OdEntry&, std::span<const uint8_t>) -> Result<void, SdoAbort> {
        return Unexpected(SdoAbort::kDeviceState);
      });
  EXPECT_THAT(Send("601#237A600010270000"), ElementsAre("581#807A600022000008"));
  EXPECT_EQ(od_.Get<int32_t>(0x607A, 0), 0);
}

TEST_F(SdoServerTest, Upload_StaleCacheHook_AbortsHardware) {
  od_.SetReadHook(0x6064, 0, [](const OdEntry&, OdBytes&) -> Result<void, SdoAbort> {
    return Unexpected(SdoAbort::kHardware);
  });
  EXPECT_THAT(Send("601#4064600000000000"), ElementsAre("581#8064600000000606"));
}

// ---- Protocol errors ----------------------------------------------------------------------

TEST_F(SdoServerTest, UnknownCommandSpecifier_AbortsUnknownCommand) {
  EXPECT_THAT(Send("601#E000100000000000"), ElementsAre("581#8000100001000405"));
}

TEST_F(SdoServerTest, SegmentWhileIdle_AbortsUnknownCommand) {
  EXPECT_THAT(Send("601#6000000000000000"), ElementsAre("581#8000000001000405"));
  EXPECT_THAT(Send("601#0041414141414141"), ElementsAre("581#8041414101000405"));
}

TEST_F(SdoServerTest, WrongSegmentKindMidTransfer_AbortsWithTransferIndex) {
  EXPECT_THAT(Send("601#4008100000000000"), ElementsAre("581#4108100014000000"));
  EXPECT_THAT(Send("601#0041414141414141"), ElementsAre("581#8008100001000405"));
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, FrameNotEightBytes_DroppedWithoutAnswer) {
  EXPECT_THAT(Send("601#40001000"), IsEmpty());
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, OtherCobIdExtendedOrRtr_NotConsumed) {
  for (const char* text : {"602#4000100000000000", "00000601#4000100000000000", "601#R8"}) {
    sent_.clear();
    EXPECT_FALSE(server_.OnFrame(ParseCanFrame(text).value(), At(0))) << text;
    EXPECT_THAT(sent_, IsEmpty());
  }
}

TEST_F(SdoServerTest, NodeId_ChangesCobIds) {
  server_.set_node_id(0x7F);
  EXPECT_EQ(server_.request_cob_id(), 0x67Fu);
  EXPECT_THAT(Send("67F#4000100000000000"), ElementsAre("5FF#4300100092010200"));
}

// ---- Segmented ----------------------------------------------------------------------------

TEST_F(SdoServerTest, SegmentedUpload_TwentyCharacterString_ThreeSegments) {
  EXPECT_THAT(Send("601#4008100000000000"), ElementsAre("581#4108100014000000"));
  EXPECT_EQ(server_.state(), SdoServerState::kUploadSegmentReq);
  EXPECT_THAT(Send("601#6000000000000000"), ElementsAre("581#00545653204C4D36"));  // "TVS LM6"
  EXPECT_THAT(Send("601#7000000000000000"), ElementsAre("581#1032392067617465"));  // "29 gate"
  EXPECT_THAT(Send("601#6000000000000000"), ElementsAre("581#0377617920763100"));  // "way v1"
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, SegmentedUpload_EmptyString_OneEmptyLastSegment) {
  EXPECT_THAT(Send("601#4004200000000000"), ElementsAre("581#4104200000000000"));
  EXPECT_THAT(Send("601#6000000000000000"), ElementsAre("581#0F00000000000000"));
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, SegmentedUpload_ToggleNotAlternated_AbortsToggleBit) {
  EXPECT_THAT(Send("601#4008100000000000"), ElementsAre("581#4108100014000000"));
  EXPECT_THAT(Send("601#6000000000000000"), ElementsAre("581#00545653204C4D36"));
  EXPECT_THAT(Send("601#6000000000000000"), ElementsAre("581#8008100000000305"));
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, SegmentedDownload_TwelveBytes_StoresString) {
  EXPECT_THAT(Send("601#210020000C000000"), ElementsAre("581#6000200000000000"));
  EXPECT_THAT(Send("601#0068656C6C6F2077"), ElementsAre("581#2000000000000000"));  // "hello w"
  EXPECT_THAT(Send("601#156F726C64210000"), ElementsAre("581#3000000000000000"));  // "orld!"
  EXPECT_EQ(Label(0x2000), "hello world!");
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, SegmentedDownload_ToggleNotAlternated_AbortsToggleBit) {
  EXPECT_THAT(Send("601#210020000C000000"), ElementsAre("581#6000200000000000"));
  EXPECT_THAT(Send("601#0068656C6C6F2077"), ElementsAre("581#2000000000000000"));
  EXPECT_THAT(Send("601#056F726C64210000"), ElementsAre("581#8000200000000305"));
  EXPECT_EQ(Label(0x2000), "");
}

TEST_F(SdoServerTest, SegmentedDownload_LastSegmentRefusedByHook_AbortInsteadOfResponse) {
  od_.SetWriteHook(
      0x2000, 0, [](const OdEntry&, std::span<const uint8_t>) -> Result<void, SdoAbort> {
        return Unexpected(SdoAbort::kLocalControl);
      });
  EXPECT_THAT(Send("601#2100200003000000"), ElementsAre("581#6000200000000000"));
  EXPECT_THAT(Send("601#0941424300000000"), ElementsAre("581#8000200021000008"));
}

TEST_F(SdoServerTest, ClientAbort_EndsTransferSilently) {
  EXPECT_THAT(Send("601#4008100000000000"), ElementsAre("581#4108100014000000"));
  EXPECT_THAT(Send("601#8008100000000405"), IsEmpty());
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
  EXPECT_EQ(server_.NextDeadline(), std::nullopt);
}

TEST_F(SdoServerTest, NewInitiateMidTransfer_RestartsWithNewTransfer) {
  EXPECT_THAT(Send("601#210020000C000000"), ElementsAre("581#6000200000000000"));
  EXPECT_THAT(Send("601#4000100000000000"), ElementsAre("581#4300100092010200"));
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, Reset_DropsTransferWithoutAnswer) {
  EXPECT_THAT(Send("601#4008100000000000"), ElementsAre("581#4108100014000000"));
  sent_.clear();
  server_.Reset();
  EXPECT_THAT(sent_, IsEmpty());
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
  EXPECT_THAT(Send("601#6000000000000000"), ElementsAre("581#8000000001000405"));
}

// ---- Timeout ------------------------------------------------------------------------------

TEST_F(SdoServerTest, Timeout_SegmentedUploadStalls_AbortsAfterOneSecond) {
  EXPECT_THAT(Send("601#4008100000000000", 0), ElementsAre("581#4108100014000000"));
  EXPECT_EQ(server_.NextDeadline(), At(1000));
  EXPECT_THAT(Tick(999), IsEmpty());
  EXPECT_THAT(Tick(1000), ElementsAre("581#8008100000000405"));
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
  EXPECT_THAT(Tick(5000), IsEmpty());
}

TEST_F(SdoServerTest, Timeout_MeasuredFromLastFrame) {
  EXPECT_THAT(Send("601#210020000C000000", 0), ElementsAre("581#6000200000000000"));
  EXPECT_THAT(Send("601#0068656C6C6F2077", 800), ElementsAre("581#2000000000000000"));
  EXPECT_EQ(server_.NextDeadline(), At(1800));
  EXPECT_THAT(Tick(1500), IsEmpty());
  EXPECT_THAT(Tick(1800), ElementsAre("581#8000200000000405"));
}

TEST_F(SdoServerTest, Timeout_IdleServer_NoDeadline) {
  EXPECT_EQ(server_.NextDeadline(), std::nullopt);
  EXPECT_THAT(Tick(100000), IsEmpty());
}

TEST(SdoServerConfigTest, Timeout_Configurable) {
  ObjectDictionary od = ObjectDictionary::Build({kTable}).value();
  std::vector<std::string> sent;
  SdoServer server(od, {.node_id = 2, .timeout = milliseconds(50)}, [&](const CanFrame& f) {
    sent.push_back(ToString(f));
  });
  EXPECT_TRUE(server.OnFrame(ParseCanFrame("602#4008100000000000").value(), At(10)));
  server.Tick(At(59));
  server.Tick(At(60));
  EXPECT_THAT(sent, ElementsAre("582#4108100014000000", "582#8008100000000405"));
}

// ---- Block download -----------------------------------------------------------------------

TEST_F(SdoServerTest, BlockDownload_TwentyBytesWithCrc_Stored) {
  EXPECT_THAT(Send("601#C601200014000000"), ElementsAre("581#A40120007F000000"));
  EXPECT_THAT(Send("601#0101020304050607"), IsEmpty());
  EXPECT_THAT(Send("601#0208090A0B0C0D0E"), IsEmpty());
  EXPECT_THAT(Send("601#830F101112131400"), ElementsAre("581#A2037F0000000000"));
  EXPECT_EQ(server_.state(), SdoServerState::kDownloadBlockEndReq);
  // n = 1 unused byte, CRC-16 of bytes 1..20 = 0xEAD3.
  EXPECT_THAT(Send("601#C5D3EA0000000000"), ElementsAre("581#A100000000000000"));
  EXPECT_THAT(od_.GetBytes(0x2001, 0), ElementsAreArray({1,  2,  3,  4,  5,  6,  7,  8,  9,  10,
                                                         11, 12, 13, 14, 15, 16, 17, 18, 19, 20}));
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, BlockDownload_WrongCrc_AbortsCrcError) {
  EXPECT_THAT(Send("601#C601200003000000"), ElementsAre("581#A40120007F000000"));
  EXPECT_THAT(Send("601#8101020300000000"), ElementsAre("581#A2017F0000000000"));
  EXPECT_THAT(Send("601#D100000000000000"), ElementsAre("581#8001200004000405"));
  EXPECT_THAT(od_.GetBytes(0x2001, 0), IsEmpty());
}

TEST_F(SdoServerTest, BlockDownload_ClientWithoutCrc_CrcIgnored) {
  EXPECT_THAT(Send("601#C201200003000000"), ElementsAre("581#A40120007F000000"));
  EXPECT_THAT(Send("601#8101020300000000"), ElementsAre("581#A2017F0000000000"));
  EXPECT_THAT(Send("601#D100000000000000"), ElementsAre("581#A100000000000000"));
  EXPECT_THAT(od_.GetBytes(0x2001, 0), ElementsAre(1, 2, 3));
}

TEST_F(SdoServerTest, BlockDownload_SizeMismatch_AbortsTypeMismatch) {
  EXPECT_THAT(Send("601#C201200005000000"), ElementsAre("581#A40120007F000000"));
  EXPECT_THAT(Send("601#8101020300000000"), ElementsAre("581#A2017F0000000000"));
  EXPECT_THAT(Send("601#D100000000000000"), ElementsAre("581#8001200010000706"));
}

TEST_F(SdoServerSmallBlockTest, BlockDownload_LostSegment_AckReportsLastInSequence) {
  EXPECT_THAT(Send("601#C201200014000000"), ElementsAre("581#A401200002000000"));
  // Sub-block 1: segments 1 and 2.
  EXPECT_THAT(Send("601#0101020304050607"), IsEmpty());
  EXPECT_THAT(Send("601#0208090A0B0C0D0E"), ElementsAre("581#A202020000000000"));
  // Sub-block 2: segment 1 is lost; the last one (seqno 2) arrives out of sequence.
  EXPECT_THAT(Send("601#82FFFFFFFFFFFFFF"), ElementsAre("581#A200020000000000"));
  EXPECT_EQ(server_.state(), SdoServerState::kDownloadBlockSubBlock);
  // The client repeats from the segment after ackseq 0.
  EXPECT_THAT(Send("601#810F101112131400"), ElementsAre("581#A201020000000000"));
  EXPECT_THAT(Send("601#C500000000000000"), ElementsAre("581#A100000000000000"));
  EXPECT_EQ(od_.GetBytes(0x2001, 0).size(), 20u);
  EXPECT_EQ(od_.GetBytes(0x2001, 0)[19], 20);
}

TEST_F(SdoServerTest, BlockDownload_ReadOnly_AbortsAtInitiate) {
  EXPECT_THAT(Send("601#C608100014000000"), ElementsAre("581#8008100002000106"));
}

TEST_F(SdoServerTest, BlockDownload_ClientAbortDuringSubBlock_Idle) {
  EXPECT_THAT(Send("601#C601200014000000"), ElementsAre("581#A40120007F000000"));
  EXPECT_THAT(Send("601#0101020304050607"), IsEmpty());
  EXPECT_THAT(Send("601#8001200000000405"), IsEmpty());
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, BlockDownload_StallInSubBlock_AbortsTimeout) {
  EXPECT_THAT(Send("601#C601200014000000", 0), ElementsAre("581#A40120007F000000"));
  EXPECT_THAT(Send("601#0101020304050607", 10), IsEmpty());
  EXPECT_THAT(Tick(1009), IsEmpty());
  EXPECT_THAT(Tick(1010), ElementsAre("581#8001200000000405"));
}

// ---- Block upload -------------------------------------------------------------------------

TEST_F(SdoServerTest, BlockUpload_TwentyCharacterString_OneSubBlockWithCrc) {
  EXPECT_THAT(Send("601#A40810007F000000"), ElementsAre("581#C608100014000000"));
  EXPECT_EQ(server_.state(), SdoServerState::kUploadBlockStartReq);
  EXPECT_THAT(Send("601#A300000000000000"),
              ElementsAre("581#01545653204C4D36", "581#0232392067617465", "581#8377617920763100"));
  // n = 1; CRC-16 of "TVS LM629 gateway v1" = 0xB38A.
  EXPECT_THAT(Send("601#A2037F0000000000"), ElementsAre("581#C58AB30000000000"));
  EXPECT_THAT(Send("601#A100000000000000"), IsEmpty());
  EXPECT_EQ(server_.state(), SdoServerState::kIdle);
}

TEST_F(SdoServerTest, BlockUpload_ClientBlockSizeTwo_TwoSubBlocks) {
  EXPECT_THAT(Send("601#A008100002000000"), ElementsAre("581#C608100014000000"));
  EXPECT_THAT(Send("601#A300000000000000"),
              ElementsAre("581#01545653204C4D36", "581#0232392067617465"));
  EXPECT_THAT(Send("601#A202020000000000"), ElementsAre("581#8177617920763100"));
  EXPECT_THAT(Send("601#A201020000000000"), ElementsAre("581#C500000000000000"));  // no CRC
  EXPECT_THAT(Send("601#A100000000000000"), IsEmpty());
}

TEST_F(SdoServerTest, BlockUpload_PartialAck_RepeatsFromAckseq) {
  EXPECT_THAT(Send("601#A40810007F000000"), ElementsAre("581#C608100014000000"));
  EXPECT_THAT(Send("601#A300000000000000"),
              ElementsAre("581#01545653204C4D36", "581#0232392067617465", "581#8377617920763100"));
  EXPECT_THAT(Send("601#A2017F0000000000"),
              ElementsAre("581#0132392067617465", "581#8277617920763100"));
  EXPECT_THAT(Send("601#A2027F0000000000"), ElementsAre("581#C58AB30000000000"));
}

TEST_F(SdoServerTest, BlockUpload_AckseqBeyondSent_AbortsInvalidSequence) {
  EXPECT_THAT(Send("601#A40810007F000000"), ElementsAre("581#C608100014000000"));
  EXPECT_THAT(Send("601#A300000000000000").size(), 3u);
  EXPECT_THAT(Send("601#A2047F0000000000"), ElementsAre("581#8008100003000405"));
}

TEST_F(SdoServerTest, BlockUpload_BlockSizeZero_AbortsInvalidBlockSize) {
  EXPECT_THAT(Send("601#A408100000000000"), ElementsAre("581#8008100002000405"));
  EXPECT_THAT(Send("601#A408100080000000"), ElementsAre("581#8008100002000405"));  // 128
}

TEST_F(SdoServerTest, BlockUpload_BelowProtocolSwitchThreshold_SwitchesToSegmented) {
  EXPECT_THAT(Send("601#A40810007F150000"), ElementsAre("581#4108100014000000"));  // pst 21
  EXPECT_EQ(server_.state(), SdoServerState::kUploadSegmentReq);
  EXPECT_THAT(Send("601#A40010007F040000"), ElementsAre("581#4300100092010200"));  // pst 4
}

TEST_F(SdoServerTest, BlockUpload_MissingObject_AbortsNoObject) {
  EXPECT_THAT(Send("601#A40210007F000000"), ElementsAre("581#8002100000000206"));
}

TEST_F(SdoServerTest, BlockUpload_StartTwice_AbortsUnknownCommand) {
  EXPECT_THAT(Send("601#A40810007F000000"), ElementsAre("581#C608100014000000"));
  EXPECT_THAT(Send("601#A300000000000000").size(), 3u);
  EXPECT_THAT(Send("601#A300000000000000"), ElementsAre("581#8008100001000405"));
}

// ---- Robustness -------------------------------------------------------------------------

// Deterministic random frames (fixed seed) biased towards valid command specifiers and the
// test table's indices: the server must never crash, must answer only on 0x581 with DLC 8,
// and never emit more than one full sub-block per received frame.
TEST_F(SdoServerTest, RandomFrames_AnswersWellFormed) {
  std::mt19937 rng(20261214);
  const uint8_t kCommands[] = {0x00, 0x10, 0x15, 0x21, 0x20, 0x22, 0x23, 0x2B, 0x2F, 0x40, 0x60,
                               0x70, 0x80, 0xA0, 0xA2, 0xA3, 0xA1, 0xA4, 0xC6, 0xC2, 0xC1, 0xE0};
  const uint16_t kIndices[] = {0x1000, 0x1008, 0x1017, 0x2000, 0x2001, 0x2002, 0x6060, 0x1234};
  int ms = 0;
  for (int i = 0; i < 20000; ++i) {
    CanFrame f;
    f.id = 0x601;
    f.len = 8;
    for (auto& b : f.data)
      b = static_cast<uint8_t>(rng());
    if (rng() % 4 != 0)
      f.data[0] = kCommands[rng() % std::size(kCommands)];
    if (rng() % 2 == 0) {
      const uint16_t index = kIndices[rng() % std::size(kIndices)];
      f.data[1] = static_cast<uint8_t>(index);
      f.data[2] = static_cast<uint8_t>(index >> 8);
      f.data[3] = static_cast<uint8_t>(rng() % 2);
    }
    ms += static_cast<int>(rng() % 300);
    sent_.clear();
    ASSERT_TRUE(server_.OnFrame(f, At(ms)));
    server_.Tick(At(ms));
    ASSERT_LE(sent_.size(), size_t{kSdoMaxBlockSize} + 1) << ToString(f);
    for (const std::string& out : sent_) {
      ASSERT_EQ(out.substr(0, 4), "581#") << ToString(f);
      ASSERT_EQ(out.size(), 4u + 16u) << ToString(f);
    }
  }
}

}  // namespace
}  // namespace tvs::protocol::canopen
