#include "protocol/link/frame.h"

#include <gtest/gtest.h>

#include <array>
#include <vector>

#include "protocol/link/link_test_util.h"

namespace tvs::protocol::link {

void PrintTo(DecodeStatus s, std::ostream* os) { *os << Describe(s); }

namespace {

using testing::FromHex;
using testing::ToHex;

// Feeds bytes one at a time; returns every status other than kNeedMore, and the content of
// every kFrame, in order.
struct Fed {
  std::vector<DecodeStatus> statuses;
  std::vector<std::vector<uint8_t>> frames;
};
Fed Feed(Decoder& d, const std::vector<uint8_t>& bytes) {
  Fed fed;
  for (uint8_t b : bytes) {
    const DecodeStatus s = d.Process(b);
    if (s == DecodeStatus::kNeedMore) {
      continue;
    }
    fed.statuses.push_back(s);
    if (s == DecodeStatus::kFrame) {
      fed.frames.emplace_back(d.content(), d.content() + d.content_size());
    }
  }
  return fed;
}

std::vector<uint8_t> Cat(std::vector<uint8_t> a, const std::vector<uint8_t>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

const std::vector<uint8_t> kHelloFrame = FromHex("7E 01 01 01 D8 BC 7E");
const std::vector<uint8_t> kHelloContent = FromHex("01 01 01");

class FrameDecoderTest : public ::testing::Test {
 protected:
  std::array<uint8_t, kMaxFrameSize> buffer_{};
  Decoder decoder_{buffer_.data(), buffer_.size()};
};

TEST(FrameEncoder, HelloRequest_MatchesHandComputedBytes) {
  EXPECT_EQ(ToHex(testing::Framed(kHelloContent.data(), kHelloContent.size())),
            "7E 01 01 01 D8 BC 7E");
}

TEST(FrameEncoder, FlagAndEscapeInContent_AreStuffed) {
  const std::vector<uint8_t> content = FromHex("01 7E 7D");
  // CRC-16/CCITT-FALSE of 01 7E 7D is 0x7FC0 (computed by hand with the reference script).
  EXPECT_EQ(ToHex(testing::Framed(content.data(), content.size())), "7E 01 7D 5E 7D 5D 7F C0 7E");
}

TEST(FrameEncoder, EmptyContent_ReturnsZero) {
  std::array<uint8_t, 16> out{};
  EXPECT_EQ(EncodeFrame(out.data(), 0, out.data(), out.size()), 0u);
}

TEST(FrameEncoder, ContentAboveMax_ReturnsZero) {
  std::vector<uint8_t> content(kMaxContentSize + 1, 0x11);
  std::vector<uint8_t> out(1000);
  EXPECT_EQ(EncodeFrame(content.data(), content.size(), out.data(), out.size()), 0u);
}

TEST(FrameEncoder, WorstCaseMaxContent_Is252Bytes) {
  std::vector<uint8_t> content(kMaxContentSize, kFlag);
  std::vector<uint8_t> out(kMaxEncodedFrameSize + 8, 0xAA);
  // Every content byte escapes (2 x 123 + 2 flags = 248) and the two CRC bytes take 2 to 4
  // more, so the frame is 250..252 bytes and never passes kMaxEncodedFrameSize.
  const size_t n = EncodeFrame(content.data(), content.size(), out.data(), kMaxEncodedFrameSize);
  EXPECT_GE(n, 2 * kMaxContentSize + 4);
  EXPECT_LE(n, kMaxEncodedFrameSize);
  EXPECT_EQ(out[kMaxEncodedFrameSize], 0xAA);
}

TEST(FrameEncoder, CapacityOneShort_ReturnsZeroAndStaysInBounds) {
  std::array<uint8_t, 16> out;
  out.fill(0xAA);
  EXPECT_EQ(EncodeFrame(kHelloContent.data(), kHelloContent.size(), out.data(), 6), 0u);
  EXPECT_EQ(out[6], 0xAA);
  EXPECT_EQ(EncodeFrame(kHelloContent.data(), kHelloContent.size(), out.data(), 7), 7u);
}

TEST_F(FrameDecoderTest, ValidFrame_ReportsFrameOnlyAtClosingFlag) {
  for (size_t i = 0; i + 1 < kHelloFrame.size(); ++i) {
    EXPECT_EQ(decoder_.Process(kHelloFrame[i]), DecodeStatus::kNeedMore) << i;
  }
  EXPECT_EQ(decoder_.Process(kHelloFrame.back()), DecodeStatus::kFrame);
  EXPECT_EQ(ToHex(decoder_.content(), decoder_.content_size()), "01 01 01");
}

TEST_F(FrameDecoderTest, GarbageBeforeFirstFlag_IsIgnored) {
  const Fed fed = Feed(decoder_, Cat(FromHex("00 FF 7D 13 5E 01 D8 BC"), kHelloFrame));
  EXPECT_EQ(fed.statuses, std::vector<DecodeStatus>{DecodeStatus::kFrame});
  EXPECT_EQ(fed.frames.at(0), kHelloContent);
}

TEST_F(FrameDecoderTest, GarbageBetweenFrames_ReportsBadCrcThenResyncs) {
  const Fed fed = Feed(decoder_, Cat(Cat(kHelloFrame, FromHex("AA BB CC DD EE FF")), kHelloFrame));
  EXPECT_EQ(fed.statuses,
            (std::vector<DecodeStatus>{
                DecodeStatus::kFrame, DecodeStatus::kBadCrc, DecodeStatus::kFrame}));
  EXPECT_EQ(fed.frames.at(1), kHelloContent);
}

TEST_F(FrameDecoderTest, ShortGarbageBetweenFrames_ReportsTooShort) {
  const Fed fed = Feed(decoder_, Cat(Cat(kHelloFrame, FromHex("AA BB")), kHelloFrame));
  EXPECT_EQ(fed.statuses,
            (std::vector<DecodeStatus>{
                DecodeStatus::kFrame, DecodeStatus::kTooShort, DecodeStatus::kFrame}));
}

TEST_F(FrameDecoderTest, BackToBackFlags_AreIdleFill) {
  const Fed fed = Feed(decoder_, Cat(FromHex("7E 7E 7E"), Cat(kHelloFrame, FromHex("7E 7E"))));
  EXPECT_EQ(fed.statuses, std::vector<DecodeStatus>{DecodeStatus::kFrame});
}

TEST_F(FrameDecoderTest, TruncatedFrame_ReportsTooShortAndNextFrameDecodes) {
  // The sender reset mid-frame: 4 bytes of a frame, then a whole new frame.
  const Fed fed = Feed(decoder_, Cat(FromHex("7E 01 01 01 D8"), kHelloFrame));
  EXPECT_EQ(fed.statuses,
            (std::vector<DecodeStatus>{DecodeStatus::kTooShort, DecodeStatus::kFrame}));
  EXPECT_EQ(fed.frames.at(0), kHelloContent);
}

TEST_F(FrameDecoderTest, TruncatedLongerFrame_ReportsBadCrcAndNextFrameDecodes) {
  const Fed fed = Feed(decoder_, Cat(FromHex("7E 01 02 02 00 10 0A 32"), kHelloFrame));
  EXPECT_EQ(fed.statuses, (std::vector<DecodeStatus>{DecodeStatus::kBadCrc, DecodeStatus::kFrame}));
}

TEST_F(FrameDecoderTest, FlippedBit_ReportsBadCrc) {
  std::vector<uint8_t> bad = kHelloFrame;
  bad[3] ^= 0x01;  // sequence 01 -> 00
  const Fed fed = Feed(decoder_, Cat(bad, kHelloFrame));
  EXPECT_EQ(fed.statuses, (std::vector<DecodeStatus>{DecodeStatus::kBadCrc, DecodeStatus::kFrame}));
}

TEST_F(FrameDecoderTest, AnySingleBitFlip_NeverYieldsAFrameAndNextFrameDecodes) {
  const std::vector<uint8_t> good = FromHex("7E 01 82 02 00 00 01 E2 40 3F 93 7E");
  for (size_t byte = 1; byte + 1 < good.size(); ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      std::vector<uint8_t> bad = good;
      bad[byte] ^= static_cast<uint8_t>(1u << bit);
      Decoder d(buffer_.data(), buffer_.size());
      const Fed fed = Feed(d, Cat(bad, kHelloFrame));
      ASSERT_FALSE(fed.statuses.empty());
      EXPECT_EQ(fed.statuses.back(), DecodeStatus::kFrame) << byte << ":" << bit;
      EXPECT_EQ(fed.frames.size(), 1u) << byte << ":" << bit;
      EXPECT_EQ(fed.frames.back(), kHelloContent);
    }
  }
}

TEST_F(FrameDecoderTest, EscapeAtEndOfFrame_ReportsBadEscape) {
  const Fed fed = Feed(decoder_, Cat(FromHex("7E 01 01 01 D8 BC 7D 7E"), kHelloFrame));
  EXPECT_EQ(fed.statuses,
            (std::vector<DecodeStatus>{DecodeStatus::kBadEscape, DecodeStatus::kFrame}));
}

TEST_F(FrameDecoderTest, EscapedBytes_AreUnstuffed) {
  const Fed fed = Feed(decoder_, FromHex("7E 01 7D 5E 7D 5D 7F C0 7E"));
  ASSERT_EQ(fed.statuses, std::vector<DecodeStatus>{DecodeStatus::kFrame});
  EXPECT_EQ(ToHex(fed.frames.at(0)), "01 7E 7D");
}

TEST_F(FrameDecoderTest, OversizeFrame_ReportsTooLongOnceThenResyncs) {
  std::vector<uint8_t> big{kFlag};
  big.insert(big.end(), kMaxFrameSize + 1, 0x11);  // one byte more than the buffer holds
  big.push_back(kFlag);
  const Fed fed = Feed(decoder_, Cat(big, kHelloFrame));
  EXPECT_EQ(fed.statuses,
            (std::vector<DecodeStatus>{DecodeStatus::kTooLong, DecodeStatus::kFrame}));
  EXPECT_EQ(fed.frames.at(0), kHelloContent);
}

TEST(FrameDecoder, MaxSizeFrame_FitsExactlyInMaxFrameSizeBuffer) {
  std::vector<uint8_t> content(kMaxContentSize, kEscape);
  const std::vector<uint8_t> wire = testing::Framed(content.data(), content.size());
  std::array<uint8_t, kMaxFrameSize> buffer{};
  Decoder d(buffer.data(), buffer.size());
  const Fed fed = Feed(d, wire);
  ASSERT_EQ(fed.statuses, std::vector<DecodeStatus>{DecodeStatus::kFrame});
  EXPECT_EQ(fed.frames.at(0), content);
}

TEST(FrameDecoder, SmallBuffer_ReportsTooLongAndNeverWritesPastIt) {
  std::array<uint8_t, 16> storage;
  storage.fill(0xA5);
  Decoder d(storage.data(), 8);  // bytes 8..15 are a guard
  const Fed fed =
      Feed(d, FromHex("7E 01 81 01 01 00 01 00 02 00 7A 12 00 00 7D 5D 00 0F 42 40 73 8E 7E"));
  EXPECT_EQ(fed.statuses, std::vector<DecodeStatus>{DecodeStatus::kTooLong});
  for (size_t i = 8; i < storage.size(); ++i) {
    EXPECT_EQ(storage[i], 0xA5) << i;
  }
}

TEST_F(FrameDecoderTest, Reset_DropsPartialFrameAndWaitsForFlag) {
  Feed(decoder_, FromHex("7E 01 01"));
  decoder_.Reset();
  // Without the reset these bytes would complete a (bad) frame; now they are pre-flag noise.
  const Fed fed = Feed(decoder_, Cat(FromHex("01 D8 BC"), kHelloFrame));
  EXPECT_EQ(fed.statuses, std::vector<DecodeStatus>{DecodeStatus::kFrame});
}

}  // namespace
}  // namespace tvs::protocol::link
