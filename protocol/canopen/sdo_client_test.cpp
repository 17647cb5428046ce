#include "protocol/canopen/sdo_client.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <deque>
#include <string>
#include <vector>

#include "protocol/canopen/object_dictionary.h"
#include "protocol/canopen/sdo_server.h"
#include "protocol/result_matchers.h"

namespace tvs::protocol::canopen {
namespace {

using std::chrono::milliseconds;
using ::testing::ElementsAre;
using ::testing::IsEmpty;
using tvs::testing::IsError;
using tvs::testing::IsOkAndHolds;

constexpr OdEntry kTable[] = {
    {.index = 0x1000,
     .name = "Device type",
     .access = OdAccess::kConst,
     .default_value = 0x00020192},
    {.index = 0x1008,
     .name = "Manufacturer device name",
     .type = OdDataType::kVisibleString,
     .access = OdAccess::kConst,
     .default_string = "TVS LM629 gateway v1"},  // 20 characters: 3 segments
    {.index = 0x1017,
     .name = "Producer heartbeat time",
     .type = OdDataType::kUnsigned16,
     .access = OdAccess::kRw},
    {.index = 0x2000,
     .name = "Label",
     .type = OdDataType::kVisibleString,
     .access = OdAccess::kRw,
     .capacity = 32},
    {.index = 0x6064, .name = "Position actual value", .type = OdDataType::kInteger32},
};

/// CRC-16-CCITT (SdoBlockCrc) of "TVS LM629 gateway v1", little-endian as on the wire.
const std::string kDeviceNameCrc = "8AB3";   // 0xB38A, checked with an independent XMODEM CRC
const std::string kNineBytesCrc = "7E4A";    // 0x4A7E of "axis-one!"
const std::string kTwentyBytesCrc = "450D";  // 0x0D45 of "twenty bytes of text"

TimePoint At(int ms) { return TimePoint{} + milliseconds(ms); }

std::vector<uint8_t> Bytes(std::string_view s) { return std::vector<uint8_t>(s.begin(), s.end()); }

/// The client and the real SdoServer over an in-memory bus: frames are queued and delivered
/// by Pump(), so no call nests inside another; `log_` keeps every frame in can-utils form.
class SdoClientServerTest : public ::testing::Test {
 protected:
  SdoClientServerTest() : SdoClientServerTest(SdoServerConfig{.node_id = 5}) {}
  explicit SdoClientServerTest(SdoServerConfig config)
      : od_(ObjectDictionary::Build({kTable}).value()),
        server_(od_, config, [this](const CanFrame& f) { queue_.push_back(f); }),
        client_(SdoClientConfig{.node_id = 5}, [this](const CanFrame& f) { queue_.push_back(f); }) {
  }

  void Pump(int ms = 0) {
    while (!queue_.empty()) {
      const CanFrame f = queue_.front();
      queue_.pop_front();
      log_.push_back(ToString(f));
      if (!server_.OnFrame(f, At(ms))) {
        client_.OnFrame(f, At(ms));
      }
    }
  }

  ObjectDictionary od_;
  SdoServer server_;
  SdoClient client_;
  std::deque<CanFrame> queue_;
  std::vector<std::string> log_;
};

TEST_F(SdoClientServerTest, ExpeditedUpload_FourBytes_ReturnsValue) {
  client_.StartUpload(0x1000, 0, At(0));
  Pump();
  EXPECT_THAT(log_, ElementsAre("605#4000100000000000", "585#4300100092010200"));
  EXPECT_FALSE(client_.busy());
  ASSERT_TRUE(client_.done());
  EXPECT_THAT(*client_.result(), IsOkAndHolds(ElementsAre(0x92, 0x01, 0x02, 0x00)));
}

TEST_F(SdoClientServerTest, SegmentedUpload_TwentyBytes_ReturnsString) {
  client_.StartUpload(0x1008, 0, At(0));
  Pump();
  EXPECT_THAT(log_,
              ElementsAre("605#4008100000000000",
                          "585#4108100014000000",
                          "605#6000000000000000",
                          "585#00545653204C4D36",  // "TVS LM6"
                          "605#7000000000000000",
                          "585#1032392067617465",  // "29 gate"
                          "605#6000000000000000",
                          "585#0377617920763100"));  // "way v1", n = 1, c = 1
  EXPECT_THAT(client_.TakeResult().value(), IsOkAndHolds(Bytes("TVS LM629 gateway v1")));
  EXPECT_FALSE(client_.done());
}

TEST_F(SdoClientServerTest, ExpeditedDownload_TwoBytes_WritesObject) {
  const uint8_t value[] = {0xE8, 0x03};
  client_.StartDownload(0x1017, 0, value, At(0));
  Pump();
  EXPECT_THAT(log_, ElementsAre("605#2B171000E8030000", "585#6017100000000000"));
  EXPECT_THAT(*client_.result(), IsOkAndHolds(IsEmpty()));
  EXPECT_EQ(od_.Get<uint16_t>(0x1017, 0), 1000);
}

TEST_F(SdoClientServerTest, SegmentedDownload_NineBytes_WritesString) {
  const std::vector<uint8_t> value = Bytes("axis-one!");
  client_.StartDownload(0x2000, 0, value, At(0));
  Pump();
  EXPECT_THAT(log_,
              ElementsAre("605#2100200009000000",
                          "585#6000200000000000",
                          "605#00617869732D6F6E",  // "axis-on", t = 0
                          "585#2000000000000000",
                          "605#1B65210000000000",  // "e!", t = 1, n = 5, c = 1
                          "585#3000000000000000"));
  EXPECT_THAT(*client_.result(), IsOkAndHolds(IsEmpty()));
  const auto stored = od_.GetBytes(0x2000, 0);
  EXPECT_EQ(std::string(stored.begin(), stored.end()), "axis-one!");
}

TEST_F(SdoClientServerTest, SegmentedDownload_Empty_SendsOneEmptyLastSegment) {
  client_.StartDownload(0x2000, 0, {}, At(0));
  Pump();
  EXPECT_THAT(log_,
              ElementsAre("605#2100200000000000",
                          "585#6000200000000000",
                          "605#0F00000000000000",
                          "585#2000000000000000"));
  EXPECT_THAT(*client_.result(), IsOkAndHolds(IsEmpty()));
}

TEST_F(SdoClientServerTest, Upload_MissingObject_ReturnsServerAbort) {
  client_.StartUpload(0x9999, 0, At(0));
  Pump();
  EXPECT_THAT(log_, ElementsAre("605#4099990000000000", "585#8099990000000206"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kNoObject));
}

TEST_F(SdoClientServerTest, Download_ReadOnly_ReturnsServerAbort) {
  const uint8_t value[] = {1, 2, 3, 4};
  client_.StartDownload(0x6064, 0, value, At(0));
  Pump();
  EXPECT_THAT(log_, ElementsAre("605#2364600001020304", "585#8064600002000106"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kReadOnly));
}

TEST_F(SdoClientServerTest, Completion_CalledOnceWithResult) {
  int calls = 0;
  client_.set_completion([&](const SdoTransferResult& r) {
    ++calls;
    EXPECT_THAT(r, IsOkAndHolds(ElementsAre(0x92, 0x01, 0x02, 0x00)));
  });
  client_.StartUpload(0x1000, 0, At(0));
  Pump();
  EXPECT_EQ(calls, 1);
}

TEST_F(SdoClientServerTest, BlockUpload_TwentyBytes_OneSubBlockWithCrc) {
  client_.StartBlockUpload(0x1008, 0, At(0));
  Pump();
  EXPECT_THAT(log_,
              ElementsAre("605#A40810007F000000",  // initiate, cc = 1, blksize 127, pst 0
                          "585#C608100014000000",  // sc = 1, size 20
                          "605#A300000000000000",  // start
                          "585#01545653204C4D36",  // seqno 1
                          "585#0232392067617465",  // seqno 2
                          "585#8377617920763100",  // seqno 3, c = 1
                          "605#A2037F0000000000",  // ack 3, blksize 127
                          "585#C5" + kDeviceNameCrc + "0000000000",  // end, n = 1, CRC
                          "605#A100000000000000"));
  EXPECT_THAT(*client_.result(), IsOkAndHolds(Bytes("TVS LM629 gateway v1")));
}

TEST_F(SdoClientServerTest, BlockUpload_SmallBlockSize_SeveralSubBlocks) {
  client_.StartBlockUpload(0x1008, 0, At(0), /*block_size=*/2);
  Pump();
  EXPECT_THAT(log_,
              ElementsAre("605#A408100002000000",
                          "585#C608100014000000",
                          "605#A300000000000000",
                          "585#01545653204C4D36",
                          "585#0232392067617465",
                          "605#A202020000000000",  // sub-block 1 acked
                          "585#8177617920763100",  // seqno 1 of sub-block 2, c = 1
                          "605#A201020000000000",
                          "585#C5" + kDeviceNameCrc + "0000000000",
                          "605#A100000000000000"));
  EXPECT_THAT(*client_.result(), IsOkAndHolds(Bytes("TVS LM629 gateway v1")));
}

TEST_F(SdoClientServerTest, BlockDownload_NineBytes_WritesWithCrc) {
  const std::vector<uint8_t> value = Bytes("axis-one!");
  client_.StartBlockDownload(0x2000, 0, value, At(0));
  Pump();
  EXPECT_THAT(log_,
              ElementsAre("605#C600200009000000",                   // cc = 1, s = 1, size 9
                          "585#A40020007F000000",                   // sc = 1, blksize 127
                          "605#01617869732D6F6E",                   // seqno 1 "axis-on"
                          "605#8265210000000000",                   // seqno 2, c = 1, "e!"
                          "585#A2027F0000000000",                   // ack 2
                          "605#D5" + kNineBytesCrc + "0000000000",  // end, n = 5, CRC
                          "585#A100000000000000"));
  EXPECT_THAT(*client_.result(), IsOkAndHolds(IsEmpty()));
  const auto stored = od_.GetBytes(0x2000, 0);
  EXPECT_EQ(std::string(stored.begin(), stored.end()), "axis-one!");
}

class SdoClientSmallServerBlockTest : public SdoClientServerTest {
 protected:
  SdoClientSmallServerBlockTest()
      : SdoClientServerTest(SdoServerConfig{.node_id = 5, .block_size = 2}) {}
};

TEST_F(SdoClientSmallServerBlockTest, BlockDownload_TwentyBytes_FollowsServerBlockSize) {
  const std::vector<uint8_t> value = Bytes("twenty bytes of text");
  client_.StartBlockDownload(0x2000, 0, value, At(0));
  Pump();
  EXPECT_THAT(log_,
              ElementsAre("605#C600200014000000",
                          "585#A400200002000000",  // sc = 1, blksize 2
                          "605#017477656E747920",  // "twenty "
                          "605#026279746573206F",  // "bytes o"
                          "585#A202020000000000",  // ack 2, blksize 2
                          "605#8166207465787400",  // "f text", c = 1
                          "585#A201020000000000",
                          "605#C5" + kTwentyBytesCrc + "0000000000",  // end, n = 1
                          "585#A100000000000000"));
  EXPECT_THAT(*client_.result(), IsOkAndHolds(IsEmpty()));
  const auto stored = od_.GetBytes(0x2000, 0);
  EXPECT_EQ(std::string(stored.begin(), stored.end()), "twenty bytes of text");
}

// ---- Scripted server: exact frames for error paths --------------------------------------

class SdoClientTest : public ::testing::Test {
 protected:
  SdoClientTest()
      : client_(SdoClientConfig{.node_id = 5, .timeout = milliseconds(1000)},
                [this](const CanFrame& f) { sent_.push_back(ToString(f)); }) {}

  /// Feeds the server's frame `text` at `ms`; returns what the client sent in answer.
  std::vector<std::string> Reply(std::string_view text, int ms = 0) {
    sent_.clear();
    client_.OnFrame(ParseCanFrame(text).value(), At(ms));
    return sent_;
  }

  SdoClient client_;
  std::vector<std::string> sent_;
};

TEST_F(SdoClientTest, Upload_NoAnswer_TimesOutAndSendsAbort) {
  client_.StartUpload(0x1000, 0, At(0));
  EXPECT_THAT(sent_, ElementsAre("605#4000100000000000"));
  EXPECT_EQ(client_.NextDeadline(), At(1000));
  sent_.clear();
  client_.Tick(At(999));
  EXPECT_TRUE(client_.busy());
  EXPECT_THAT(sent_, IsEmpty());
  client_.Tick(At(1000));
  EXPECT_THAT(sent_, ElementsAre("605#8000100000000405"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kTimeout));
  EXPECT_EQ(client_.NextDeadline(), std::nullopt);
}

TEST_F(SdoClientTest, Timeout_IsConfigurable_AndRestartsOnEachRequest) {
  client_.set_timeout(milliseconds(20));
  client_.StartUpload(0x1008, 0, At(0));
  EXPECT_THAT(Reply("585#4108100014000000", 15), ElementsAre("605#6000000000000000"));
  EXPECT_EQ(client_.NextDeadline(), At(35));
  client_.Tick(At(34));
  EXPECT_TRUE(client_.busy());
  client_.Tick(At(35));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kTimeout));
}

TEST_F(SdoClientTest, UploadSegment_WrongToggle_AbortsWithToggleBit) {
  client_.StartUpload(0x1008, 0, At(0));
  EXPECT_THAT(Reply("585#4108100014000000"), ElementsAre("605#6000000000000000"));
  // Toggle set in the first segment: must be 0.
  EXPECT_THAT(Reply("585#10545653204C4D36"), ElementsAre("605#8008100000000305"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kToggleBit));
}

TEST_F(SdoClientTest, DownloadSegment_WrongToggleEcho_AbortsWithToggleBit) {
  const std::vector<uint8_t> value = Bytes("axis-one!");
  client_.StartDownload(0x2000, 0, value, At(0));
  EXPECT_THAT(Reply("585#6000200000000000"), ElementsAre("605#00617869732D6F6E"));
  EXPECT_THAT(Reply("585#3000000000000000"), ElementsAre("605#8000200000000305"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kToggleBit));
}

TEST_F(SdoClientTest, UploadSegmented_MoreBytesThanIndicated_AbortsTypeMismatch) {
  client_.StartUpload(0x1008, 0, At(0));
  EXPECT_THAT(Reply("585#4108100005000000"), ElementsAre("605#6000000000000000"));
  EXPECT_THAT(Reply("585#01545653204C4D36"), ElementsAre("605#8008100010000706"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kTypeMismatch));
}

TEST_F(SdoClientTest, UploadSegmented_FewerBytesThanIndicated_AbortsTypeMismatch) {
  client_.StartUpload(0x1008, 0, At(0));
  EXPECT_THAT(Reply("585#4108100014000000"), ElementsAre("605#6000000000000000"));
  EXPECT_THAT(Reply("585#01545653204C4D36"), ElementsAre("605#8008100010000706"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kTypeMismatch));
}

TEST_F(SdoClientTest, UploadExpedited_NoSizeIndicated_ReturnsFourBytes) {
  client_.StartUpload(0x1000, 0, At(0));
  EXPECT_THAT(Reply("585#4200100011223344"), IsEmpty());
  EXPECT_THAT(*client_.result(), IsOkAndHolds(ElementsAre(0x11, 0x22, 0x33, 0x44)));
}

TEST_F(SdoClientTest, UploadExpedited_OneByte_ReturnsOneByte) {
  client_.StartUpload(0x1001, 0, At(0));
  EXPECT_THAT(Reply("585#4F01100081000000"), IsEmpty());
  EXPECT_THAT(*client_.result(), IsOkAndHolds(ElementsAre(0x81)));
}

TEST_F(SdoClientTest, InitiateResponse_OtherIndex_AbortsParameterIncompatible) {
  client_.StartUpload(0x1000, 0, At(0));
  EXPECT_THAT(Reply("585#4301100092010200"), ElementsAre("605#8000100043000406"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kParameterIncompatible));
}

TEST_F(SdoClientTest, UnexpectedResponse_AbortsUnknownCommand) {
  client_.StartUpload(0x1000, 0, At(0));
  // A download response to an upload request.
  EXPECT_THAT(Reply("585#6000100000000000"), ElementsAre("605#8000100001000405"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kUnknownCommand));
}

TEST_F(SdoClientTest, UndefinedCommandSpecifier_AbortsUnknownCommand) {
  client_.StartUpload(0x1000, 0, At(0));
  EXPECT_THAT(Reply("585#E000100000000000"), ElementsAre("605#8000100001000405"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kUnknownCommand));
}

TEST_F(SdoClientTest, OtherNodesAndShortFrames_AreIgnored) {
  client_.StartUpload(0x1000, 0, At(0));
  sent_.clear();
  EXPECT_FALSE(client_.OnFrame(ParseCanFrame("586#4300100092010200").value(), At(0)));
  EXPECT_TRUE(client_.OnFrame(ParseCanFrame("585#43001000").value(), At(0)));
  EXPECT_THAT(sent_, IsEmpty());
  EXPECT_TRUE(client_.busy());
}

TEST_F(SdoClientTest, LateAnswerAfterTimeout_IsIgnored) {
  client_.StartUpload(0x1000, 0, At(0));
  client_.Tick(At(1000));
  EXPECT_THAT(Reply("585#4300100092010200", 1001), IsEmpty());
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kTimeout));
}

TEST_F(SdoClientTest, BlockUpload_CrcMismatch_AbortsCrcError) {
  client_.StartBlockUpload(0x1008, 0, At(0), 127);
  EXPECT_THAT(Reply("585#C608100003000000"), ElementsAre("605#A300000000000000"));
  EXPECT_THAT(Reply("585#8141424300000000"), ElementsAre("605#A2017F0000000000"));
  EXPECT_THAT(Reply("585#D100000000000000"), ElementsAre("605#8008100004000405"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kCrcError));
}

TEST_F(SdoClientTest, BlockUpload_OutOfSequence_AcksLastInSequence) {
  client_.StartBlockUpload(0x1008, 0, At(0), 3);
  EXPECT_THAT(Reply("585#C208100014000000"), ElementsAre("605#A300000000000000"));  // no CRC
  EXPECT_THAT(Reply("585#01545653204C4D36"), IsEmpty());
  EXPECT_THAT(Reply("585#0332392067617465"), ElementsAre("605#A201030000000000"));  // 2 lost
  EXPECT_THAT(Reply("585#0132392067617465"), IsEmpty());
  EXPECT_THAT(Reply("585#8277617920763100"), ElementsAre("605#A202030000000000"));
  EXPECT_THAT(Reply("585#C500000000000000"), ElementsAre("605#A100000000000000"));
  EXPECT_THAT(*client_.result(), IsOkAndHolds(Bytes("TVS LM629 gateway v1")));
}

TEST_F(SdoClientTest, BlockUpload_ServerSwitchesToExpedited_ReturnsValue) {
  client_.StartBlockUpload(0x1000, 0, At(0));
  EXPECT_THAT(Reply("585#4300100092010200"), IsEmpty());
  EXPECT_THAT(*client_.result(), IsOkAndHolds(ElementsAre(0x92, 0x01, 0x02, 0x00)));
}

TEST_F(SdoClientTest, BlockUpload_AbortDuringSubBlock_ReturnsCode) {
  client_.StartBlockUpload(0x1008, 0, At(0));
  EXPECT_THAT(Reply("585#C608100014000000"), ElementsAre("605#A300000000000000"));
  EXPECT_THAT(Reply("585#8008100000000606"), IsEmpty());
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kHardware));
}

TEST_F(SdoClientTest, BlockDownload_BlockSizeZero_AbortsInvalidBlockSize) {
  const std::vector<uint8_t> value = Bytes("axis-one!");
  client_.StartBlockDownload(0x2000, 0, value, At(0));
  EXPECT_THAT(Reply("585#A400200000000000"), ElementsAre("605#8000200002000405"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kInvalidBlockSize));
}

TEST_F(SdoClientTest, BlockDownload_PartialAck_RepeatsFromAckseq) {
  const std::vector<uint8_t> value = Bytes("fourteen bytes");  // 2 segments
  client_.StartBlockDownload(0x2000, 0, value, At(0));
  EXPECT_THAT(Reply("585#A000200005000000"),  // no CRC, blksize 5
              ElementsAre("605#01666F7572746565", "605#826E206279746573"));
  // Server got only segment 1: the client repeats segment 2 as seqno 1.
  EXPECT_THAT(Reply("585#A201050000000000"), ElementsAre("605#816E206279746573"));
  EXPECT_THAT(Reply("585#A201050000000000"), ElementsAre("605#C100000000000000"));
  EXPECT_THAT(Reply("585#A100000000000000"), IsEmpty());
  EXPECT_THAT(*client_.result(), IsOkAndHolds(IsEmpty()));
}

TEST_F(SdoClientTest, BlockDownload_NoAck_TimesOut) {
  const std::vector<uint8_t> value = Bytes("axis-one!");
  client_.StartBlockDownload(0x2000, 0, value, At(0));
  Reply("585#A40020007F000000", 10);
  client_.Tick(At(1009));
  EXPECT_TRUE(client_.busy());
  sent_.clear();
  client_.Tick(At(1010));
  EXPECT_THAT(sent_, ElementsAre("605#8000200000000405"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kTimeout));
}

TEST_F(SdoClientTest, UserAbort_SendsCodeAndEnds) {
  client_.StartUpload(0x1000, 0, At(0));
  sent_.clear();
  client_.Abort(SdoAbort::kGeneral);
  EXPECT_THAT(sent_, ElementsAre("605#8000100000000008"));
  EXPECT_THAT(*client_.result(), IsError(SdoAbort::kGeneral));
}

}  // namespace
}  // namespace tvs::protocol::canopen
