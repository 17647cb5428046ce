#include "sim/encoder.h"

#include <gtest/gtest.h>

#include <numbers>

namespace tvs::sim {
namespace {

constexpr double kCount_rad = 2 * std::numbers::pi / 4096;

TEST(Encoder, CountsPerRev_1024Lines_Is4096) { EXPECT_EQ(Encoder().counts_per_rev(), 4096); }

TEST(Encoder, CountsAt_FloorsInBothDirections) {
  const Encoder enc;
  EXPECT_EQ(enc.CountsAt(0.0), 0);
  EXPECT_EQ(enc.CountsAt(0.5 * kCount_rad), 0);
  EXPECT_EQ(enc.CountsAt(1.5 * kCount_rad), 1);
  EXPECT_EQ(enc.CountsAt(-0.1 * kCount_rad), -1);
  EXPECT_EQ(enc.CountsAt(-1.5 * kCount_rad), -2);
  EXPECT_EQ(enc.CountsAt(2 * std::numbers::pi + 0.5 * kCount_rad), 4096);
  EXPECT_EQ(enc.CountsAt(-2 * std::numbers::pi + 0.5 * kCount_rad), -4096);
}

TEST(Encoder, Update_Forward_IndexOncePerRevAtMultiplesOf4096) {
  Encoder enc(Encoder::Params{}, -0.5 * kCount_rad);  // count −1, just below the index
  std::vector<int32_t> index;
  for (int k = 0; k <= 3 * 4096; ++k) {
    const Encoder::Reading r = enc.Update((k + 0.5) * kCount_rad);
    ASSERT_EQ(r.counts, k);
    if (r.index_counts) {
      index.push_back(*r.index_counts);
    }
  }
  EXPECT_EQ(index, (std::vector<int32_t>{0, 4096, 8192, 12288}));
}

TEST(Encoder, Update_Backward_IndexWhenEnteringIndexStateFromAbove) {
  Encoder enc(Encoder::Params{}, 4096.5 * kCount_rad);  // count 4096 (an index state)
  std::vector<int32_t> index;
  for (int k = 4095; k >= -4097; --k) {
    const Encoder::Reading r = enc.Update((k + 0.5) * kCount_rad);
    ASSERT_EQ(r.counts, k);
    if (r.index_counts) {
      index.push_back(*r.index_counts);
    }
  }
  EXPECT_EQ(index, (std::vector<int32_t>{0, -4096}));
}

TEST(Encoder, Update_LargeStepAcrossIndex_ReportsIt) {
  Encoder enc(Encoder::Params{}, 4090.5 * kCount_rad);
  Encoder::Reading r = enc.Update(4125.5 * kCount_rad);  // 35 counts in one update
  EXPECT_EQ(r.counts, 4125);
  EXPECT_EQ(r.index_counts, 4096);
  r = enc.Update(4126.5 * kCount_rad);
  EXPECT_FALSE(r.index_counts.has_value());
  r = enc.Update(4000.5 * kCount_rad);
  EXPECT_EQ(r.index_counts, 4096);
}

TEST(Encoder, IndexCount_Offset_MovesTheIndex) {
  Encoder::Params p;
  p.index_count = 100;
  Encoder enc(p, 0.0);
  EXPECT_FALSE(enc.Update(99.5 * kCount_rad).index_counts.has_value());
  EXPECT_EQ(enc.Update(100.5 * kCount_rad).index_counts, 100);
  EXPECT_EQ(enc.Update(-4000.5 * kCount_rad).index_counts, 100 - 4096);
}

TEST(Encoder, Counts_WrapModulo2To32LikeTheChipRegister) {
  Encoder enc(Encoder::Params{}, 0.0);
  EXPECT_EQ(enc.Update((2147483647.5) * kCount_rad).counts, 2147483647);
  EXPECT_EQ(enc.Update((2147483648.5) * kCount_rad).counts, -2147483647 - 1);
}

TEST(Encoder, Noise_SameSeedSameCounts_ZeroStdNoNoise) {
  Encoder::Params p;
  p.noise_std_counts = 0.7;
  p.noise_seed = 42;
  Encoder a(p), b(p);
  p.noise_seed = 43;
  Encoder c(p);
  int differ_from_truth = 0;
  int differ_from_other_seed = 0;
  for (int k = 0; k < 1000; ++k) {
    const double angle = (k * 0.37) * kCount_rad;
    const int32_t ca = a.Update(angle).counts;
    ASSERT_EQ(ca, b.Update(angle).counts);
    differ_from_other_seed += ca != c.Update(angle).counts;
    differ_from_truth += ca != Encoder().CountsAt(angle);
  }
  EXPECT_GT(differ_from_truth, 100);
  EXPECT_GT(differ_from_other_seed, 100);
}

}  // namespace
}  // namespace tvs::sim
