#include "tools/tvsctl/experiment.h"

#include <gtest/gtest.h>

namespace tvs::tvsctl {
namespace {

TEST(ExperimentReferenceCounts, PaperMoves_4096PerRev) {
  EXPECT_EQ(ReferenceCounts(1, 4096), 11);
  EXPECT_EQ(ReferenceCounts(5, 4096), 57);
  EXPECT_EQ(ReferenceCounts(15, 4096), 171);
  EXPECT_EQ(ReferenceCounts(90, 4096), 1024);
  EXPECT_EQ(ReferenceCounts(360, 4096), 4096);
  EXPECT_EQ(ReferenceCounts(-1, 4096), -11);
  EXPECT_EQ(ReferenceCounts(90, 2000), 500);
}

TEST(ExperimentAnalysis, StopsShort_TimeIsLastEntryIntoBandAroundNm) {
  // A P controller stopping 2 counts short of 57: the band is around Nm = 55.
  const std::vector<MoveSample> s = {
      {1, 0}, {2, 20}, {3, 50}, {4, 53}, {5, 54}, {6, 56}, {7, 55}, {8, 55}};
  const MoveMetrics m = AnalyzeMove(5, 4096, s, 55);
  EXPECT_EQ(m.nr, 57);
  EXPECT_EQ(m.nm, 55);
  EXPECT_EQ(m.error_counts, -2);
  EXPECT_NEAR(m.error_pct, 200.0 / 57, 1e-9);
  EXPECT_DOUBLE_EQ(m.positioning_time_ms, 5);  // 53 is outside 55 ± 1, 54 inside
  EXPECT_EQ(m.overshoot_counts, 0);
  EXPECT_EQ(m.samples.size(), 8u);
}

TEST(ExperimentAnalysis, Overshoot_LeaveAndReenterBand) {
  const std::vector<MoveSample> s = {{1, 5}, {2, 11}, {3, 14}, {4, 12}, {5, 11}, {6, 11}};
  const MoveMetrics m = AnalyzeMove(1, 4096, s, 11);
  EXPECT_EQ(m.error_counts, 0);
  EXPECT_EQ(m.overshoot_counts, 3);
  EXPECT_DOUBLE_EQ(m.positioning_time_ms, 4);
}

TEST(ExperimentAnalysis, NegativeMove_OvershootIsBeyondInMoveDirection) {
  const std::vector<MoveSample> s = {{1, -5}, {2, -13}, {3, -11}};
  const MoveMetrics m = AnalyzeMove(-1, 4096, s, -11);
  EXPECT_EQ(m.overshoot_counts, 2);
  EXPECT_DOUBLE_EQ(m.positioning_time_ms, 3);
}

TEST(ExperimentAnalysis, AlwaysInBand_TimeIsFirstSample) {
  const MoveMetrics m = AnalyzeMove(1, 4096, {{0.5, 11}, {1.5, 11}}, 11);
  EXPECT_DOUBLE_EQ(m.positioning_time_ms, 0.5);
  EXPECT_DOUBLE_EQ(AnalyzeMove(1, 4096, {}, 11).positioning_time_ms, 0);
}

TEST(ExperimentRecord, SettledNeedsQuietWindowAndMotionOver) {
  const std::vector<MoveSample> s = {{10, 1}, {20, 5}, {30, 5}, {120, 5}};
  EXPECT_FALSE(RecordSettled(s, 119, true, 100));  // 5 since 20 ms: 99 ms quiet
  EXPECT_TRUE(RecordSettled(s, 120, true, 100));
  EXPECT_FALSE(RecordSettled(s, 500, false, 100));  // quiet, but the motion is not over
  EXPECT_TRUE(RecordSettled({{0, 0}, {150, 0}}, 200, true, 100));
  EXPECT_FALSE(RecordSettled({}, 500, true, 100));
  EXPECT_TRUE(RecordSettled({{0, 3}}, 100, true, 100));
}

TEST(ExperimentSummary, MaxAndMean) {
  std::vector<MoveMetrics> moves(2);
  moves[0].error_counts = -2;
  moves[0].error_pct = 4;
  moves[0].positioning_time_ms = 10;
  moves[0].overshoot_counts = 1;
  moves[0].settled = true;
  moves[1].error_counts = 1;
  moves[1].error_pct = 2;
  moves[1].positioning_time_ms = 30;
  const ExperimentSummary s = Summarize(moves);
  EXPECT_EQ(s.moves, 2);
  EXPECT_DOUBLE_EQ(s.max_error_pct, 4);
  EXPECT_DOUBLE_EQ(s.mean_error_pct, 3);
  EXPECT_EQ(s.max_abs_error_counts, 2);
  EXPECT_DOUBLE_EQ(s.mean_abs_error_counts, 1.5);
  EXPECT_DOUBLE_EQ(s.max_positioning_time_ms, 30);
  EXPECT_DOUBLE_EQ(s.mean_positioning_time_ms, 20);
  EXPECT_EQ(s.max_overshoot_counts, 1);
  EXPECT_EQ(s.settled_moves, 1);
  EXPECT_EQ(SummaryJson(s),
            "{\"moves\":2,\"max_error_pct\":4.000,\"mean_error_pct\":3.000,\"max_error_counts\":2,"
            "\"mean_error_counts\":1.500,\"max_positioning_time_ms\":30.0,"
            "\"mean_positioning_time_ms\":20.0,\"max_overshoot_counts\":1,"
            "\"mean_overshoot_counts\":0.500,\"settled_moves\":1}");
}

TEST(ExperimentMoveList, ParsesAndRejects) {
  EXPECT_EQ(ParseMoveList("1,5,15,90,360"), (std::vector<double>{1, 5, 15, 90, 360}));
  EXPECT_EQ(ParseMoveList("-2.5"), (std::vector<double>{-2.5}));
  EXPECT_TRUE(ParseMoveList("").empty());
  EXPECT_TRUE(ParseMoveList("1,,5").empty());
  EXPECT_TRUE(ParseMoveList("1,x").empty());
  EXPECT_TRUE(ParseMoveList("0").empty());
}

TEST(ExperimentFormat, MoveJsonAndTable) {
  MoveMetrics m = AnalyzeMove(5, 4096, {{1, 50}, {2, 57}}, 57);
  m.run = 2;
  m.settled = true;
  EXPECT_EQ(
      MoveJson(m),
      "{\"target_deg\":5,\"run\":2,\"nr\":57,\"nm\":57,\"error_counts\":0,\"error_pct\":0.000,"
      "\"positioning_time_ms\":2.0,\"overshoot_counts\":0,\"settled\":true,\"samples\":2}");
  EXPECT_EQ(FormatTable({m}),
            "   phi_r  run       Nr       Nm   error %  t_pos ms  overshoot  settled\n"
            "       5    2       57       57      0.00       2.0          0  yes\n");
}

}  // namespace
}  // namespace tvs::tvsctl
