#include "protocol/canopen/sdo_codec.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>
#include <string_view>

#include "protocol/result_matchers.h"

namespace tvs::protocol::canopen {
namespace {

using ::tvs::testing::IsError;
using ::tvs::testing::IsOkAndHolds;

constexpr uint32_t kRx1 = SdoRequestCobId(1);   // 0x601
constexpr uint32_t kTx1 = SdoResponseCobId(1);  // 0x581

CanFrame Parse(std::string_view text) {
  auto f = ParseCanFrame(text);
  EXPECT_TRUE(f.has_value()) << text;
  return f.value_or(CanFrame{});
}

std::string Req(const SdoRequest& m) { return ToString(EncodeSdoRequest(kRx1, m)); }
std::string Rsp(const SdoResponse& m) { return ToString(EncodeSdoResponse(kTx1, m)); }

TEST(SdoCodec, CobIds_PredefinedConnectionSet) {
  EXPECT_EQ(SdoRequestCobId(1), 0x601u);
  EXPECT_EQ(SdoResponseCobId(127), 0x5FFu);
}

// ---- Encoding, client side ---------------------------------------------------------------

TEST(SdoCodec, UploadInitiateReq_Encodes40) {
  EXPECT_EQ(Req(SdoUploadInitiateReq{0x1000, 0}), "601#4000100000000000");
}

TEST(SdoCodec, ExpeditedDownload_OneToFourBytes_EncodesSizeIndicated) {
  const uint8_t one[] = {0x01};
  const uint8_t two[] = {0xE8, 0x03};
  const uint8_t three[] = {0x01, 0x02, 0x03};
  const uint8_t four[] = {0x78, 0x56, 0x34, 0x12};
  EXPECT_EQ(Req(MakeExpeditedDownload(0x6060, 0, one)), "601#2F60600001000000");
  EXPECT_EQ(Req(MakeExpeditedDownload(0x1017, 0, two)), "601#2B171000E8030000");
  EXPECT_EQ(Req(MakeExpeditedDownload(0x2000, 1, three)), "601#2700200101020300");
  EXPECT_EQ(Req(MakeExpeditedDownload(0x607A, 0, four)), "601#237A600078563412");
}

TEST(SdoCodec, ExpeditedDownload_SizeNotIndicated_Encodes22) {
  EXPECT_EQ(Req(SdoDownloadInitiateReq{0x1017, 0, true, false, 4, {0x10, 0x00, 0x00, 0x00}}),
            "601#2217100010000000");
}

TEST(SdoCodec, SegmentedDownloadInitiate_WithAndWithoutSize) {
  EXPECT_EQ(Req(SdoDownloadInitiateReq{0x1008, 0, false, true, 20, {}}), "601#2108100014000000");
  EXPECT_EQ(Req(SdoDownloadInitiateReq{0x1008, 0, false, false, 0, {}}), "601#2008100000000000");
}

TEST(SdoCodec, DownloadSegmentReq_FullAndLast) {
  EXPECT_EQ(Req(SdoDownloadSegmentReq{false, false, 7, {'T', 'V', 'S', ' ', 'L', 'M', '6'}}),
            "601#00545653204C4D36");
  // toggle 1, last, 3 bytes: 0x10 | (7-3)<<1 | 1 = 0x19
  EXPECT_EQ(Req(SdoDownloadSegmentReq{true, true, 3, {'2', '9', '!'}}), "601#1932392100000000");
}

TEST(SdoCodec, UploadSegmentReq_Toggle) {
  EXPECT_EQ(Req(SdoUploadSegmentReq{false}), "601#6000000000000000");
  EXPECT_EQ(Req(SdoUploadSegmentReq{true}), "601#7000000000000000");
}

TEST(SdoCodec, Abort_CodeLittleEndian) {
  EXPECT_EQ(Req(SdoAbortTransfer{0x1008, 0, SdoAbort::kTimeout}), "601#8008100000000405");
  EXPECT_EQ(Rsp(SdoAbortTransfer{0x1000, 0, SdoAbort::kReadOnly}), "581#8000100002000106");
}

TEST(SdoCodec, BlockDownloadRequests_Encode) {
  EXPECT_EQ(Req(SdoBlockDownloadInitiateReq{0x2103, 0, true, true, 100}), "601#C603210064000000");
  EXPECT_EQ(Req(SdoBlockDownloadInitiateReq{0x2103, 0, false, false, 0}), "601#C003210000000000");
  EXPECT_EQ(ToString(EncodeSdoBlockSegment(kRx1, {1, false, {1, 2, 3, 4, 5, 6, 7}})),
            "601#0101020304050607");
  EXPECT_EQ(ToString(EncodeSdoBlockSegment(kRx1, {3, true, {0xAA}})), "601#83AA000000000000");
  EXPECT_EQ(Req(SdoBlockDownloadEndReq{2, 0x31C3}), "601#C9C3310000000000");
}

TEST(SdoCodec, BlockUploadRequests_Encode) {
  EXPECT_EQ(Req(SdoBlockUploadInitiateReq{0x1008, 0, true, 127, 0}), "601#A40810007F000000");
  EXPECT_EQ(Req(SdoBlockUploadInitiateReq{0x1008, 0, false, 16, 21}), "601#A008100010150000");
  EXPECT_EQ(Req(SdoBlockUploadStartReq{}), "601#A300000000000000");
  EXPECT_EQ(Req(SdoBlockAck{3, 127}), "601#A2037F0000000000");
  EXPECT_EQ(Req(SdoBlockUploadEndResp{}), "601#A100000000000000");
}

// ---- Encoding, server side ---------------------------------------------------------------

TEST(SdoCodec, ExpeditedUploadResp_FourBytes_Encodes43) {
  const uint8_t v[] = {0x92, 0x01, 0x02, 0x00};
  EXPECT_EQ(Rsp(MakeExpeditedUploadResp(0x1000, 0, v)), "581#4300100092010200");
}

TEST(SdoCodec, ExpeditedUploadResp_OneTwoThreeBytes) {
  const uint8_t one[] = {0x7F};
  const uint8_t two[] = {0xE8, 0x03};
  const uint8_t three[] = {1, 2, 3};
  EXPECT_EQ(Rsp(MakeExpeditedUploadResp(0x1001, 0, one)), "581#4F0110007F000000");
  EXPECT_EQ(Rsp(MakeExpeditedUploadResp(0x1017, 0, two)), "581#4B171000E8030000");
  EXPECT_EQ(Rsp(MakeExpeditedUploadResp(0x2000, 2, three)), "581#4700200201020300");
}

TEST(SdoCodec, SegmentedUploadResp_SizeAndSegments) {
  EXPECT_EQ(Rsp(SdoUploadInitiateResp{0x1008, 0, false, true, 20, {}}), "581#4108100014000000");
  EXPECT_EQ(Rsp(SdoUploadSegmentResp{false, false, 7, {'a', 'b', 'c', 'd', 'e', 'f', 'g'}}),
            "581#0061626364656667");
  // toggle 1, 6 bytes, last: 0x10 | 1<<1 | 1 = 0x13
  EXPECT_EQ(Rsp(SdoUploadSegmentResp{true, true, 6, {1, 2, 3, 4, 5, 6}}), "581#1301020304050600");
}

TEST(SdoCodec, DownloadResponses_Encode) {
  EXPECT_EQ(Rsp(SdoDownloadInitiateResp{0x1017, 0}), "581#6017100000000000");
  EXPECT_EQ(Rsp(SdoDownloadSegmentResp{false}), "581#2000000000000000");
  EXPECT_EQ(Rsp(SdoDownloadSegmentResp{true}), "581#3000000000000000");
}

TEST(SdoCodec, BlockResponses_Encode) {
  EXPECT_EQ(Rsp(SdoBlockDownloadInitiateResp{0x2103, 0, true, 127}), "581#A40321007F000000");
  EXPECT_EQ(Rsp(SdoBlockAck{5, 20}), "581#A205140000000000");
  EXPECT_EQ(Rsp(SdoBlockDownloadEndResp{}), "581#A100000000000000");
  EXPECT_EQ(Rsp(SdoBlockUploadInitiateResp{0x1008, 0, true, true, 20}), "581#C608100014000000");
  EXPECT_EQ(Rsp(SdoBlockUploadEndReq{1, 0xBEEF}), "581#C5EFBE0000000000");
}

// ---- Decoding ------------------------------------------------------------------------------

TEST(SdoCodec, DecodeRequest_ExpeditedDownload_TwoBytes) {
  EXPECT_THAT(DecodeSdoRequest(Parse("601#2B171000E8030000")),
              IsOkAndHolds(SdoRequest{
                  SdoDownloadInitiateReq{0x1017, 0, true, true, 2, {0xE8, 0x03, 0x00, 0x00}}}));
}

TEST(SdoCodec, DecodeRequest_ExpeditedPaddingBytes_NotCopied) {
  EXPECT_THAT(DecodeSdoRequest(Parse("601#2B171000E803FFFF")),
              IsOkAndHolds(SdoRequest{
                  SdoDownloadInitiateReq{0x1017, 0, true, true, 2, {0xE8, 0x03, 0x00, 0x00}}}));
}

TEST(SdoCodec, DecodeRequest_ExpeditedWithoutSize_SizeFour) {
  EXPECT_THAT(DecodeSdoRequest(Parse("601#2217100010000000")),
              IsOkAndHolds(SdoRequest{
                  SdoDownloadInitiateReq{0x1017, 0, true, false, 4, {0x10, 0x00, 0x00, 0x00}}}));
}

TEST(SdoCodec, DecodeRequest_SegmentedInitiate_Size) {
  EXPECT_THAT(DecodeSdoRequest(Parse("601#2108100014000000")),
              IsOkAndHolds(SdoRequest{SdoDownloadInitiateReq{0x1008, 0, false, true, 20, {}}}));
}

TEST(SdoCodec, DecodeRequest_DownloadSegment_LengthFromN) {
  EXPECT_THAT(DecodeSdoRequest(Parse("601#1932392100000000")),
              IsOkAndHolds(SdoRequest{SdoDownloadSegmentReq{true, true, 3, {'2', '9', '!'}}}));
}

TEST(SdoCodec, DecodeRequest_UploadAndAbort) {
  EXPECT_THAT(DecodeSdoRequest(Parse("601#4000100000000000")),
              IsOkAndHolds(SdoRequest{SdoUploadInitiateReq{0x1000, 0}}));
  EXPECT_THAT(DecodeSdoRequest(Parse("601#7000000000000000")),
              IsOkAndHolds(SdoRequest{SdoUploadSegmentReq{true}}));
  EXPECT_THAT(DecodeSdoRequest(Parse("601#8008100000000405")),
              IsOkAndHolds(SdoRequest{SdoAbortTransfer{0x1008, 0, SdoAbort::kTimeout}}));
}

TEST(SdoCodec, DecodeRequest_BlockMessages) {
  EXPECT_THAT(DecodeSdoRequest(Parse("601#C603210064000000")),
              IsOkAndHolds(SdoRequest{SdoBlockDownloadInitiateReq{0x2103, 0, true, true, 100}}));
  EXPECT_THAT(DecodeSdoRequest(Parse("601#C9C3310000000000")),
              IsOkAndHolds(SdoRequest{SdoBlockDownloadEndReq{2, 0x31C3}}));
  EXPECT_THAT(DecodeSdoRequest(Parse("601#A008100010150000")),
              IsOkAndHolds(SdoRequest{SdoBlockUploadInitiateReq{0x1008, 0, false, 16, 21}}));
  EXPECT_THAT(DecodeSdoRequest(Parse("601#A300000000000000")),
              IsOkAndHolds(SdoRequest{SdoBlockUploadStartReq{}}));
  EXPECT_THAT(DecodeSdoRequest(Parse("601#A2037F0000000000")),
              IsOkAndHolds(SdoRequest{SdoBlockAck{3, 127}}));
  EXPECT_THAT(DecodeSdoRequest(Parse("601#A100000000000000")),
              IsOkAndHolds(SdoRequest{SdoBlockUploadEndResp{}}));
}

TEST(SdoCodec, DecodeRequest_Ccs7_UnknownCommand) {
  EXPECT_THAT(DecodeSdoRequest(Parse("601#E000100000000000")), IsError(SdoAbort::kUnknownCommand));
}

TEST(SdoCodec, DecodeResponse_ExpeditedUpload_FourBytes) {
  EXPECT_THAT(DecodeSdoResponse(Parse("581#4300100092010200")),
              IsOkAndHolds(SdoResponse{
                  SdoUploadInitiateResp{0x1000, 0, true, true, 4, {0x92, 0x01, 0x02, 0x00}}}));
}

TEST(SdoCodec, DecodeResponse_SegmentsAndAbort) {
  EXPECT_THAT(DecodeSdoResponse(Parse("581#4108100014000000")),
              IsOkAndHolds(SdoResponse{SdoUploadInitiateResp{0x1008, 0, false, true, 20, {}}}));
  EXPECT_THAT(DecodeSdoResponse(Parse("581#1301020304050600")),
              IsOkAndHolds(SdoResponse{SdoUploadSegmentResp{true, true, 6, {1, 2, 3, 4, 5, 6}}}));
  EXPECT_THAT(DecodeSdoResponse(Parse("581#3000000000000000")),
              IsOkAndHolds(SdoResponse{SdoDownloadSegmentResp{true}}));
  EXPECT_THAT(DecodeSdoResponse(Parse("581#6017100000000000")),
              IsOkAndHolds(SdoResponse{SdoDownloadInitiateResp{0x1017, 0}}));
  EXPECT_THAT(DecodeSdoResponse(Parse("581#8000100002000106")),
              IsOkAndHolds(SdoResponse{SdoAbortTransfer{0x1000, 0, SdoAbort::kReadOnly}}));
}

TEST(SdoCodec, DecodeResponse_BlockMessages) {
  EXPECT_THAT(DecodeSdoResponse(Parse("581#A40321007F000000")),
              IsOkAndHolds(SdoResponse{SdoBlockDownloadInitiateResp{0x2103, 0, true, 127}}));
  EXPECT_THAT(DecodeSdoResponse(Parse("581#A205140000000000")),
              IsOkAndHolds(SdoResponse{SdoBlockAck{5, 20}}));
  EXPECT_THAT(DecodeSdoResponse(Parse("581#A100000000000000")),
              IsOkAndHolds(SdoResponse{SdoBlockDownloadEndResp{}}));
  EXPECT_THAT(DecodeSdoResponse(Parse("581#C608100014000000")),
              IsOkAndHolds(SdoResponse{SdoBlockUploadInitiateResp{0x1008, 0, true, true, 20}}));
  EXPECT_THAT(DecodeSdoResponse(Parse("581#C5EFBE0000000000")),
              IsOkAndHolds(SdoResponse{SdoBlockUploadEndReq{1, 0xBEEF}}));
}

TEST(SdoCodec, DecodeResponse_UndefinedScs_UnknownCommand) {
  EXPECT_THAT(DecodeSdoResponse(Parse("581#E000000000000000")), IsError(SdoAbort::kUnknownCommand));
  EXPECT_THAT(DecodeSdoResponse(Parse("581#A300000000000000")), IsError(SdoAbort::kUnknownCommand));
}

TEST(SdoCodec, DecodeBlockSegment_SeqnoAndLast) {
  EXPECT_EQ(DecodeSdoBlockSegment(Parse("601#8301020304050607")),
            (SdoBlockSegment{3, true, {1, 2, 3, 4, 5, 6, 7}}));
  EXPECT_EQ(DecodeSdoBlockSegment(Parse("601#7F00000000000000")),
            (SdoBlockSegment{127, false, {}}));
}

TEST(SdoCodec, BlockCrc_CheckValue) {
  constexpr std::string_view kCheck = "123456789";
  const auto* p = reinterpret_cast<const uint8_t*>(kCheck.data());
  EXPECT_EQ(SdoBlockCrc({p, kCheck.size()}), 0x31C3);
  // Chunked computation continues from the previous value.
  EXPECT_EQ(SdoBlockCrc({p + 4, 5}, SdoBlockCrc({p, 4})), 0x31C3);
  EXPECT_EQ(SdoBlockCrc({}), 0x0000);
}

// Decoding, re-encoding and decoding again gives the same message, for every byte pattern
// (deterministic random frames, fixed seed): the codec loses nothing it decodes.
TEST(SdoCodec, RandomFrames_DecodeEncodeDecode_Stable) {
  std::mt19937 rng(301);
  int decoded = 0;
  for (int i = 0; i < 20000; ++i) {
    CanFrame f;
    f.id = kRx1;
    f.len = 8;
    for (auto& b : f.data)
      b = static_cast<uint8_t>(rng());
    if (auto req = DecodeSdoRequest(f); req.has_value()) {
      ++decoded;
      EXPECT_THAT(DecodeSdoRequest(EncodeSdoRequest(kRx1, *req)), IsOkAndHolds(*req))
          << ToString(f);
    }
    if (auto rsp = DecodeSdoResponse(f); rsp.has_value()) {
      EXPECT_THAT(DecodeSdoResponse(EncodeSdoResponse(kTx1, *rsp)), IsOkAndHolds(*rsp))
          << ToString(f);
    }
  }
  EXPECT_GT(decoded, 15000);  // ccs 7 (1/8 of the frames) is the only undecodable request
}

}  // namespace
}  // namespace tvs::protocol::canopen
