#include "sim/lm629_trajectory.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <vector>

#include "lm629/commands.h"

namespace tvs::sim {
namespace {

using ::testing::ElementsAre;
using StartResult = Lm629Trajectory::StartResult;

constexpr uint32_t kOne = 0x10000;     // 1.0 in 16.16
constexpr uint32_t kHalf = 0x8000;     // 0.5 in 16.16
constexpr uint16_t kMoveAvp = 0x002A;  // load A, V, P absolute (datasheet / AN-693)

// LTRJ 002Ah + STT: acceleration, velocity, absolute target.
void StartMove(Lm629Trajectory& t, uint32_t a, uint32_t v, int32_t p) {
  t.LoadControlWord(kMoveAvp);
  t.LoadAcceleration(a);
  t.LoadVelocity(v);
  t.LoadPosition(p);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
}

struct Sample {
  int32_t position;
  int32_t velocity;
  bool on_target;
  friend bool operator==(const Sample&, const Sample&) = default;
};
void PrintTo(const Sample& s, std::ostream* os) {
  *os << "{" << s.position << ", 0x" << std::hex << s.velocity << std::dec << ", " << s.on_target
      << "}";
}

std::vector<Sample> StepN(Lm629Trajectory& t, int samples) {
  std::vector<Sample> out;
  for (int i = 0; i < samples; ++i) {
    t.Step();
    out.push_back({t.desired_position(), t.desired_velocity(), t.on_target()});
  }
  return out;
}

TEST(Lm629Trajectory, Reset_IsOnTargetAtZero) {
  Lm629Trajectory t;
  t.Reset();
  EXPECT_TRUE(t.on_target());
  EXPECT_EQ(t.desired_position(), 0);
  EXPECT_EQ(t.desired_velocity(), 0);
  EXPECT_FALSE(t.acceleration_loaded());
}

// a = 1, vmax = 3, target 9. By hand: speeds 1, 2, 3 (positions 1, 3, 6); then D(3) = 6 > 3
// left, so Vstop(3) = 2 (2 + 1 = 3) -> position 8; Vstop(1) = 1 lands on 9 with speed <= a;
// the next sample drops the speed to 0 and completes.
TEST(Lm629Trajectory, Trapezoid_ShortMove_ExactProfile) {
  Lm629Trajectory t;
  StartMove(t, kOne, 3 * kOne, 9);
  EXPECT_FALSE(t.on_target());
  EXPECT_THAT(StepN(t, 6),
              ElementsAre(Sample{1, 0x10000, false},
                          Sample{3, 0x20000, false},
                          Sample{6, 0x30000, false},
                          Sample{8, 0x20000, false},
                          Sample{9, 0x10000, false},
                          Sample{9, 0, true}));
}

// a = 1, vmax = 10, target 4: speeds 1, 2 then the last step of 1 lands; peak 2 < vmax.
TEST(Lm629Trajectory, Triangle_ShortMove_PeaksBelowVelocity) {
  Lm629Trajectory t;
  StartMove(t, kOne, 10 * kOne, 4);
  EXPECT_THAT(StepN(t, 4),
              ElementsAre(Sample{1, 0x10000, false},
                          Sample{3, 0x20000, false},
                          Sample{4, 0x10000, false},
                          Sample{4, 0, true}));
}

// a = 0.5, vmax = 1, target 3: positions 0.5, 1.5, 2.5 (RDDP floors: 0, 1, 2) with speeds
// 0.5, 1, 1 (D(1) = 1 + 0.5 = 1.5 <= 1.5 left at sample 3); then 0.5 lands on 3.
TEST(Lm629Trajectory, FractionalAcceleration_RddpReportsWholeCounts) {
  Lm629Trajectory t;
  StartMove(t, kHalf, kOne, 3);
  EXPECT_THAT(StepN(t, 5),
              ElementsAre(Sample{0, 0x8000, false},
                          Sample{1, 0x10000, false},
                          Sample{2, 0x10000, false},
                          Sample{3, 0x8000, false},
                          Sample{3, 0, true}));
  EXPECT_EQ(t.desired_position_fp(), int64_t{3} << 16);
}

TEST(Lm629Trajectory, NegativeTarget_MirrorsProfile) {
  Lm629Trajectory t;
  StartMove(t, kOne, 3 * kOne, -9);
  EXPECT_THAT(StepN(t, 6),
              ElementsAre(Sample{-1, -0x10000, false},
                          Sample{-3, -0x20000, false},
                          Sample{-6, -0x30000, false},
                          Sample{-8, -0x20000, false},
                          Sample{-9, -0x10000, false},
                          Sample{-9, 0, true}));
}

TEST(Lm629Trajectory, RelativePosition_AddsToLastTarget) {
  Lm629Trajectory t;
  StartMove(t, kOne, 10 * kOne, 4);
  StepN(t, 4);
  t.LoadControlWord(lm629::kTrajLoadPosition | lm629::kTrajPositionRelative);  // 0003h
  t.LoadPosition(-4);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  EXPECT_EQ(t.target_position(), 0);
  EXPECT_THAT(StepN(t, 4),
              ElementsAre(Sample{3, -0x10000, false},
                          Sample{1, -0x20000, false},
                          Sample{0, -0x10000, false},
                          Sample{0, 0, true}));
}

// Relative velocity adds (signed) to the working velocity; the result is clamped at 0.
TEST(Lm629Trajectory, RelativeVelocity_AddsToWorkingVelocityClampedAtZero) {
  Lm629Trajectory t;
  StartMove(t, kOne, 3 * kOne, 100);
  t.LoadControlWord(lm629::kTrajLoadVelocity | lm629::kTrajVelocityRelative);  // 000Ch
  t.LoadVelocity(2 * kOne);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  EXPECT_EQ(t.velocity(), 5 * kOne);
  t.LoadControlWord(lm629::kTrajLoadVelocity | lm629::kTrajVelocityRelative);
  t.LoadVelocity(static_cast<uint32_t>(-9 * static_cast<int32_t>(kOne)));
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  EXPECT_EQ(t.velocity(), 0u);
}

// a = 0: the generator cannot accelerate, so the move never starts nor completes.
TEST(Lm629Trajectory, ZeroAcceleration_NeverMovesNorCompletes) {
  Lm629Trajectory t;
  StartMove(t, 0, kOne, 10);
  StepN(t, 100);
  EXPECT_EQ(t.desired_position(), 0);
  EXPECT_FALSE(t.on_target());
}

// Velocity mode, a = 0.5, v = 1 forward: speeds 0.5, 1, 1, 1; positions 0.5, 1.5, 2.5, 3.5.
TEST(Lm629Trajectory, VelocityModeForward_RampsThenHolds) {
  Lm629Trajectory t;
  t.LoadControlWord(0x1828);  // velocity mode, forward, load A and V
  t.LoadAcceleration(kHalf);
  t.LoadVelocity(kOne);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  EXPECT_THAT(StepN(t, 4),
              ElementsAre(Sample{0, 0x8000, false},
                          Sample{1, 0x10000, false},
                          Sample{2, 0x10000, false},
                          Sample{3, 0x10000, false}));
}

// Reverse: RDDV is signed (C0000001h..3FFFFFFFh range) and RDDP floors -0.5 to -1.
TEST(Lm629Trajectory, VelocityModeReverse_NegativeVelocity) {
  Lm629Trajectory t;
  t.LoadControlWord(0x0828);  // velocity mode, reverse, load A and V
  t.LoadAcceleration(kHalf);
  t.LoadVelocity(kOne);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  EXPECT_THAT(StepN(t, 2), ElementsAre(Sample{-1, -0x8000, false}, Sample{-2, -0x10000, false}));
  EXPECT_EQ(static_cast<uint32_t>(t.desired_velocity()), 0xFFFF0000u);
}

// Smooth stop (0400h) from 1.0 at a = 0.5: one sample at 0.5, then stopped and complete.
TEST(Lm629Trajectory, SmoothStop_DeceleratesAtAcceleration) {
  Lm629Trajectory t;
  t.LoadControlWord(0x1828);
  t.LoadAcceleration(kHalf);
  t.LoadVelocity(kOne);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  StepN(t, 3);  // position 2.5, speed 1
  t.LoadControlWord(lm629::kTrajStopSmoothly);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  EXPECT_THAT(StepN(t, 2), ElementsAre(Sample{3, 0x8000, false}, Sample{3, 0, true}));
  EXPECT_EQ(t.desired_position_fp(), 0x30000);  // 2.5 + 0.5
}

// Abrupt stop (0200h): velocity 0 at the next sample, target := current position.
TEST(Lm629Trajectory, AbruptStop_StopsAtNextSample) {
  Lm629Trajectory t;
  StartMove(t, kOne, 3 * kOne, 9);
  StepN(t, 2);  // position 3, speed 2
  t.LoadControlWord(lm629::kTrajStopAbruptly);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  EXPECT_THAT(StepN(t, 2), ElementsAre(Sample{3, 0, true}, Sample{3, 0, true}));
  EXPECT_EQ(t.target_position(), 3);
}

TEST(Lm629Trajectory, MotorOffStop_ReportsMotorOffAndStops) {
  Lm629Trajectory t;
  StartMove(t, kOne, 3 * kOne, 9);
  StepN(t, 2);
  t.LoadControlWord(lm629::kTrajMotorOff);
  EXPECT_EQ(t.Start(), StartResult::kMotorOff);
  EXPECT_EQ(t.desired_velocity(), 0);
  EXPECT_THAT(StepN(t, 1), ElementsAre(Sample{3, 0, true}));
}

TEST(Lm629Trajectory, AccelerationChangeDuringPositionMove_Rejected) {
  Lm629Trajectory t;
  StartMove(t, kOne, 3 * kOne, 9);
  StepN(t, 1);
  t.LoadControlWord(lm629::kTrajLoadAcceleration);
  t.LoadAcceleration(2 * kOne);
  EXPECT_TRUE(t.acceleration_loaded());
  EXPECT_EQ(t.Start(), StartResult::kRejectedAccelerationChange);
  EXPECT_TRUE(t.acceleration_loaded());  // still pending
  EXPECT_EQ(t.acceleration(), kOne);     // working register unchanged
  // The move goes on unchanged; once complete, the same STT is accepted.
  EXPECT_THAT(StepN(t, 5),
              ElementsAre(Sample{3, 0x20000, false},
                          Sample{6, 0x30000, false},
                          Sample{8, 0x20000, false},
                          Sample{9, 0x10000, false},
                          Sample{9, 0, true}));
  EXPECT_EQ(t.Start(), StartResult::kStarted);
  EXPECT_FALSE(t.acceleration_loaded());
  EXPECT_EQ(t.acceleration(), 2 * kOne);
}

TEST(Lm629Trajectory, AccelerationChangeInVelocityMode_Accepted) {
  Lm629Trajectory t;
  t.LoadControlWord(0x1828);
  t.LoadAcceleration(kHalf);
  t.LoadVelocity(4 * kOne);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  StepN(t, 1);                // speed 0.5
  t.LoadControlWord(0x1820);  // velocity mode forward, load A
  t.LoadAcceleration(kOne);
  EXPECT_EQ(t.Start(), StartResult::kStarted);
  EXPECT_THAT(StepN(t, 1), ElementsAre(Sample{2, 0x18000, false}));  // 0.5 + 1.5
}

// On-the-fly velocity change (LTRJ 0008h + STT): decelerate at a to the new velocity and
// still land exactly. a = 1, vmax 3 -> 1 after three samples (position 6), target 20.
TEST(Lm629Trajectory, VelocityChangeOnTheFly_DeceleratesToNewVelocity) {
  Lm629Trajectory t;
  StartMove(t, kOne, 3 * kOne, 20);
  StepN(t, 3);
  t.LoadControlWord(lm629::kTrajLoadVelocity);
  t.LoadVelocity(kOne);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  const std::vector<Sample> s = StepN(t, 14);
  EXPECT_EQ(s[0], (Sample{8, 0x20000, false}));
  EXPECT_EQ(s[1], (Sample{9, 0x10000, false}));
  EXPECT_EQ(s[11], (Sample{19, 0x10000, false}));
  EXPECT_EQ(s[12], (Sample{20, 0x10000, false}));
  EXPECT_EQ(s[13], (Sample{20, 0, true}));
}

// Loads are buffered: nothing changes until STT, and a value loaded by an earlier LTRJ is
// still transferred by the STT after a later LTRJ.
TEST(Lm629Trajectory, DoubleBuffer_LoadsWaitForStart) {
  Lm629Trajectory t;
  t.LoadControlWord(lm629::kTrajLoadAcceleration | lm629::kTrajLoadVelocity);
  t.LoadAcceleration(kOne);
  t.LoadVelocity(10 * kOne);
  t.LoadControlWord(lm629::kTrajLoadPosition);
  t.LoadPosition(4);
  StepN(t, 2);
  EXPECT_EQ(t.desired_position(), 0);
  EXPECT_EQ(t.velocity(), 0u);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  EXPECT_EQ(t.acceleration(), kOne);
  EXPECT_EQ(t.velocity(), 10 * kOne);
  EXPECT_EQ(t.target_position(), 4);
  EXPECT_THAT(StepN(t, 4),
              ElementsAre(Sample{1, 0x10000, false},
                          Sample{3, 0x20000, false},
                          Sample{4, 0x10000, false},
                          Sample{4, 0, true}));
}

// New target behind the current motion: brake at a, come back, land exactly.
TEST(Lm629Trajectory, TargetChangeBehind_OvershootsThenReturns) {
  Lm629Trajectory t;
  StartMove(t, kOne, 3 * kOne, 100);
  StepN(t, 3);  // position 6, speed 3
  t.LoadControlWord(lm629::kTrajLoadPosition);
  t.LoadPosition(5);
  ASSERT_EQ(t.Start(), StartResult::kStarted);
  EXPECT_THAT(
      StepN(t, 3),
      ElementsAre(Sample{8, 0x20000, false}, Sample{9, 0x10000, false}, Sample{9, 0, false}));
  for (int i = 0; i < 20 && !t.on_target(); ++i) {
    t.Step();
  }
  EXPECT_TRUE(t.on_target());
  EXPECT_EQ(t.desired_position(), 5);
}

TEST(Lm629Trajectory, ShiftOrigin_MovesPositionAndTarget) {
  Lm629Trajectory t;
  StartMove(t, kOne, 3 * kOne, 9);
  StepN(t, 2);  // position 3
  t.ShiftOrigin(3);
  EXPECT_EQ(t.desired_position(), 0);
  EXPECT_EQ(t.target_position(), 6);
  StepN(t, 4);
  EXPECT_TRUE(t.on_target());
  EXPECT_EQ(t.desired_position(), 6);
}

TEST(Lm629Trajectory, HoldAt_FollowsRealPosition) {
  Lm629Trajectory t;
  t.HoldAt(-1234);
  EXPECT_TRUE(t.on_target());
  EXPECT_EQ(t.desired_position(), -1234);
  EXPECT_EQ(t.target_position(), -1234);
}

// Properties over a grid of parameters: speed never exceeds vmax, never changes by more
// than a per sample, the move completes and lands exactly on the target, and a move too
// short to reach vmax (distance < vmax²/a) peaks below vmax (the triangle case).
TEST(Lm629Trajectory, Properties_BoundedAndExactOverParameterGrid) {
  const uint32_t accelerations[] = {1, 9, 15, 457, 0x4000, kOne, 3 * kOne + 7};
  const uint32_t velocities[] = {0x4000, 0x51EB8, 0x6D3A0, 1855426, 5 * kOne, 40 * kOne + 3};
  const int32_t targets[] = {1, -1, 7, 100, -1000, 4096, 65535};
  int moves = 0;
  for (uint32_t a : accelerations) {
    for (uint32_t v : velocities) {
      for (int32_t p : targets) {
        Lm629Trajectory t;
        StartMove(t, a, v, p);
        int64_t prev_v = 0;
        int64_t peak = 0;
        int steps = 0;
        while (!t.on_target() && steps < 3'000'000) {
          t.Step();
          ++steps;
          const int64_t vel = t.desired_velocity();
          ASSERT_LE(std::llabs(vel), int64_t{v}) << a << " " << v << " " << p;
          ASSERT_LE(std::llabs(vel - prev_v), int64_t{a}) << a << " " << v << " " << p;
          peak = std::max<int64_t>(peak, std::llabs(vel));
          prev_v = vel;
        }
        ASSERT_TRUE(t.on_target()) << a << " " << v << " " << p;
        ASSERT_EQ(t.desired_position_fp(), int64_t{p} << 16) << a << " " << v << " " << p;
        const int64_t dist = int64_t{std::abs(p)} << 16;
        if (dist * a < int64_t{v} * v) {
          EXPECT_LT(peak, int64_t{v}) << a << " " << v << " " << p;
        }
        ++moves;
      }
    }
  }
  EXPECT_EQ(moves, 7 * 6 * 7);
}

}  // namespace
}  // namespace tvs::sim
