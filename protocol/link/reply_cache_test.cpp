#include "protocol/link/reply_cache.h"

#include <gtest/gtest.h>

#include <array>

namespace tvs::protocol::link {
namespace {

class ReplyCacheTest : public ::testing::Test {
 protected:
  std::array<uint8_t, 8> storage_{};
  ReplyCache cache_{storage_.data(), storage_.size()};
  const uint8_t reply_[5] = {0x01, 0x83, 0x04, 0x00, 0x00};
};

TEST_F(ReplyCacheTest, Empty_FindsNothing) {
  size_t n = 0;
  EXPECT_EQ(cache_.Find(0, 0, &n), nullptr);
}

TEST_F(ReplyCacheTest, SameSequenceAndCrc_ReturnsStoredReply) {
  cache_.Store(4, 0x67E0, reply_, sizeof reply_);
  size_t n = 0;
  const uint8_t* hit = cache_.Find(4, 0x67E0, &n);
  ASSERT_NE(hit, nullptr);
  ASSERT_EQ(n, 5u);
  EXPECT_EQ(hit[1], 0x83);
  EXPECT_EQ(hit[4], 0x00);
}

TEST_F(ReplyCacheTest, SameSequenceOtherCrc_IsNewRequest) {
  cache_.Store(4, 0x67E0, reply_, sizeof reply_);
  size_t n = 0;
  EXPECT_EQ(cache_.Find(4, 0x67E1, &n), nullptr);
}

TEST_F(ReplyCacheTest, OtherSequenceSameCrc_IsNewRequest) {
  cache_.Store(4, 0x67E0, reply_, sizeof reply_);
  size_t n = 0;
  EXPECT_EQ(cache_.Find(5, 0x67E0, &n), nullptr);
}

TEST_F(ReplyCacheTest, Clear_ForgetsReply) {
  cache_.Store(4, 0x67E0, reply_, sizeof reply_);
  cache_.Clear();
  size_t n = 0;
  EXPECT_EQ(cache_.Find(4, 0x67E0, &n), nullptr);
}

TEST_F(ReplyCacheTest, ReplyLargerThanStorage_ClearsInsteadOfOverflowing) {
  cache_.Store(4, 0x67E0, reply_, sizeof reply_);
  const uint8_t big[9] = {};
  cache_.Store(5, 0x1111, big, sizeof big);
  size_t n = 0;
  EXPECT_EQ(cache_.Find(5, 0x1111, &n), nullptr);
  EXPECT_EQ(cache_.Find(4, 0x67E0, &n), nullptr);
  EXPECT_FALSE(cache_.valid());
}

}  // namespace
}  // namespace tvs::protocol::link
