#include "sim/plant.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <thread>
#include <vector>

#include "sim/plant_reference.h"

namespace tvs::sim {
namespace {

constexpr double kSample_s = 256e-6;
constexpr PwmInput kOff{true, false, 0};

PwmInput Pwm(int signed_magnitude) {
  return {false, signed_magnitude < 0, static_cast<uint8_t>(std::abs(signed_magnitude))};
}

PlantParams WithStaticFriction(double static_Nm) {
  PlantParams p;
  p.friction.static_Nm = static_Nm;
  return p;
}

TEST(Plant, AtRest_MotorOff_StaysAtRest) {
  Plant plant;
  for (int k = 0; k < 100; ++k) {
    const PlantOutput out = plant.Step(kSample_s, kOff);
    ASSERT_EQ(out.encoder_counts, 0);
    ASSERT_FALSE(out.index_counts.has_value());
  }
  EXPECT_EQ(plant.angle_rad(), 0.0);
  EXPECT_EQ(plant.current_A(), 0.0);
}

TEST(Plant, Stick_DriveBelowStaticFriction_ShaftHeldExactly) {
  // Level 1: 10.6 V / 128 = 83 mV → 9.7 mA → 0.44 mNm, below T_S = 1 mNm.
  Plant plant(WithStaticFriction(1e-3));
  for (int k = 0; k < 1000; ++k) {
    ASSERT_EQ(plant.Step(kSample_s, Pwm(1)).encoder_counts, 0);
  }
  EXPECT_EQ(plant.angle_rad(), 0.0);
  EXPECT_EQ(plant.speed_rad_per_s(), 0.0);
  EXPECT_TRUE(plant.stuck());
  // Bridge resistance is in series in the on- and the off-time (sink-pair short).
  EXPECT_NEAR(plant.current_A(), (10.6 / 128) / (7.39 + 1.15), 1e-9);
}

TEST(Plant, Breakaway_DriveAboveStaticFriction_ShaftTurnsInDriveDirection) {
  Plant plant(WithStaticFriction(1e-3));
  for (int k = 0; k < 1000; ++k) {  // level 3: 34 mA → 1.5 mNm > T_S
    plant.Step(kSample_s, Pwm(-3));
  }
  EXPECT_FALSE(plant.stuck());
  EXPECT_LT(plant.speed_rad_per_s(), -1.0);
  EXPECT_LT(plant.encoder_counts(), -100);
}

TEST(Plant, SpinDown_Coasting_StopsAtCoulombViscousDistanceAndNeverReverses) {
  for (const double w0 : {50.0, -50.0}) {
    Plant plant;
    plant.Reset(0.0, w0);
    double last_angle = 0.0;
    int samples = 0;
    while (!plant.stuck() && samples < 100000) {
      plant.Step(kSample_s, kOff);
      ++samples;
      ASSERT_GE(plant.speed_rad_per_s() * w0, 0.0) << samples;
      ASSERT_GE((plant.angle_rad() - last_angle) * w0, 0.0) << samples;
      ASSERT_EQ(plant.current_A(), 0.0);
      last_angle = plant.angle_rad();
    }
    for (int k = 0; k < 100; ++k) {
      plant.Step(kSample_s, kOff);
    }
    EXPECT_EQ(plant.speed_rad_per_s(), 0.0);
    EXPECT_EQ(plant.angle_rad(), last_angle);
    // J·dω/dt = −T_C − b·ω: θ_stop = (J/b)·(ω0 − (T_C/b)·ln(1 + b·ω0/T_C)) = 6.26 rad. The
    // Stribeck bump below ~0.5 rad/s adds < 0.001 rad.
    const double j = 1.085e-6, b = 5e-7, tc = 2e-4, w = std::abs(w0);
    const double stop = (j / b) * (w - (tc / b) * std::log(1 + b * w / tc));
    EXPECT_NEAR(std::abs(plant.angle_rad()), stop, 0.005 * stop);
    // Deceleration time: (J/b)·ln(1 + b·ω0/T_C) = 256 ms.
    EXPECT_NEAR(samples * kSample_s, (j / b) * std::log(1 + b * w / tc), 0.01);
  }
}

TEST(Plant, MotorOff_AfterDrive_CurrentDecaysThroughDiodesToZeroNotBelow) {
  Plant plant;
  plant.Step(kSample_s, Pwm(127));
  EXPECT_GT(plant.current_A(), 0.8);
  plant.Step(kSample_s, kOff);  // 14 V + back-EMF across 0.75 mH: ≈ 50 µs to zero
  EXPECT_EQ(plant.current_A(), 0.0);
  for (int k = 0; k < 10; ++k) {
    plant.Step(kSample_s, kOff);
    ASSERT_EQ(plant.current_A(), 0.0);
  }
  EXPECT_GT(plant.speed_rad_per_s(), 0.0);  // still coasting forward
}

TEST(Plant, FullDuty_SteadyState_IsNoLoadSpeedAt12VMinusBridgeDrop) {
  Plant plant;
  for (int k = 0; k < 400; ++k) {  // 102 ms ≫ τm
    plant.Step(kSample_s, Pwm(128));
  }
  // Steady state: i = (T_C + b·ω)/kt and ke·ω = 12 − 1.4 − (R + Rb)·i, solved for ω.
  const double kt = 0.0452, ke = 0.045257, r = 7.39 + 1.15, b = 5e-7, tc = 2e-4;
  const double w = (10.6 - r * tc / kt) / (ke + r * b / kt);
  EXPECT_NEAR(plant.speed_rad_per_s(), w, 1e-4 * w);
  EXPECT_NEAR(w / (2 * std::numbers::pi), 37.07, 0.01);  // Set A at 12 V: "about 35 rev/s"
  EXPECT_NEAR(plant.current_A(), (tc + b * w) / kt, 1e-5);
}

TEST(Plant, FullDuty_Stall_CurrentIsSupplyOverMotorPlusBridgeResistance) {
  PlantParams p;
  p.motor.inertia_kg_m2 = 1e3;  // shaft effectively locked
  Plant plant(p);
  for (int k = 0; k < 40; ++k) {
    plant.Step(kSample_s, Pwm(128));
  }
  // (12 − 1.4) / (7.39 + 1.15) = 1.241 A: under the L298's 2 A rating (ST L298 datasheet).
  EXPECT_NEAR(plant.current_A(), 10.6 / 8.54, 1e-3);
}

TEST(Plant, Encoder_Forward_CountsFollowAngleAndIndexOncePerRev) {
  Plant plant;
  const Encoder reference;
  std::vector<int32_t> index;
  for (int k = 0; k < 400; ++k) {
    const PlantOutput out = plant.Step(kSample_s, Pwm(100));
    ASSERT_EQ(out.encoder_counts, reference.CountsAt(plant.angle_rad()));
    if (out.index_counts) {
      index.push_back(*out.index_counts);
    }
  }
  const int revs = static_cast<int>(plant.encoder_counts() / 4096);
  ASSERT_GE(revs, 2);
  ASSERT_EQ(static_cast<int>(index.size()), revs);
  for (int r = 0; r < revs; ++r) {
    EXPECT_EQ(index[r], 4096 * (r + 1));
  }
}

TEST(Plant, Encoder_Backward_NegativeCountsAndIndexAtMinus4096) {
  Plant plant;
  std::vector<int32_t> index;
  while (plant.encoder_counts() > -5000) {
    const PlantOutput out = plant.Step(kSample_s, Pwm(-127));
    if (out.index_counts) {
      index.push_back(*out.index_counts);
    }
  }
  EXPECT_EQ(index, std::vector<int32_t>{-4096});
}

TEST(Plant, SubstepInvariance_EightVersus64_AgreeOnAReversingProfile) {
  PlantParams fine;
  fine.substeps_per_sample = 64;
  Plant coarse_plant;
  Plant fine_plant(fine);
  double max_speed = 0.0, max_speed_diff = 0.0, max_angle_diff = 0.0, max_current_diff = 0.0;
  for (int k = 0; k < 600; ++k) {
    const PwmInput pwm = k < 100 ? Pwm(127) : k < 200 ? Pwm(-90) : k < 300 ? kOff : Pwm(20);
    coarse_plant.Step(kSample_s, pwm);
    fine_plant.Step(kSample_s, pwm);
    max_speed = std::max(max_speed, std::abs(fine_plant.speed_rad_per_s()));
    max_speed_diff = std::max(
        max_speed_diff, std::abs(coarse_plant.speed_rad_per_s() - fine_plant.speed_rad_per_s()));
    max_angle_diff =
        std::max(max_angle_diff, std::abs(coarse_plant.angle_rad() - fine_plant.angle_rad()));
    max_current_diff =
        std::max(max_current_diff, std::abs(coarse_plant.current_A() - fine_plant.current_A()));
  }
  EXPECT_LT(max_speed_diff, 0.005 * max_speed);
  // Two counts over a 153 ms profile of ~30 rad travel with two reversals and a coast: the
  // residue is the bridge drop and friction held over a 32 µs sub-step, and the 1-sub-step
  // pause at a reversal. Measured against 256 sub-steps: 1 → 35 counts,
  // 2 → 12.9, 4 → 4.5, 8 → 1.6, 16 → 0.59, 64 → 0.09 (first-order convergence).
  EXPECT_LT(max_angle_diff, 2 * 2 * std::numbers::pi / 4096);
  EXPECT_LT(max_current_diff, 0.03);
}

TEST(Plant, WholeSampleFastPath_AgreesWithSubSteppedModel) {
  PlantParams slow_params;
  slow_params.whole_sample_fast_path = false;
  Plant fast;
  fast.set_slip_path(false);  // the exact fast path only (the slip path: PlantSlipPath test)
  Plant slow(slow_params);
  double max_angle_diff = 0.0, max_speed_diff = 0.0, max_current_diff = 0.0;
  for (int k = 0; k < 1400; ++k) {
    // Accelerate, reverse, coast, creep, hold below breakaway, move again.
    const PwmInput pwm = k < 100    ? Pwm(127)
                         : k < 200  ? Pwm(-90)
                         : k < 300  ? kOff
                         : k < 700  ? Pwm(20)
                         : k < 1000 ? Pwm(0)
                         : k < 1200 ? Pwm(40)
                                    : Pwm(-2);
    const PlantOutput a = fast.Step(kSample_s, pwm);
    const PlantOutput b = slow.Step(kSample_s, pwm);
    ASSERT_EQ(a.index_counts, b.index_counts) << k;
    max_angle_diff = std::max(max_angle_diff, std::abs(fast.angle_rad() - slow.angle_rad()));
    max_speed_diff =
        std::max(max_speed_diff, std::abs(fast.speed_rad_per_s() - slow.speed_rad_per_s()));
    max_current_diff = std::max(max_current_diff, std::abs(fast.current_A() - slow.current_A()));
  }
  EXPECT_LT(max_angle_diff, 1e-9);
  EXPECT_LT(max_speed_diff, 1e-9);
  EXPECT_LT(max_current_diff, 1e-9);
  EXPECT_GT(fast.whole_sample_steps(), 900);  // most samples take the fast path (978)
  EXPECT_EQ(slow.whole_sample_steps(), 0);
}

TEST(Plant, WholeSampleFastPath_HeldByStiction_IdenticalToSubSteps) {
  PlantParams slow_params = WithStaticFriction(1e-3);
  slow_params.whole_sample_fast_path = false;
  Plant fast(WithStaticFriction(1e-3));
  Plant slow(slow_params);
  for (int k = 0; k < 100; ++k) {
    fast.Step(kSample_s, Pwm(1));
    slow.Step(kSample_s, Pwm(1));
  }
  EXPECT_GE(fast.whole_sample_steps(), 99);
  EXPECT_NEAR(fast.current_A(), slow.current_A(), 1e-15);
  EXPECT_EQ(fast.angle_rad(), 0.0);
  EXPECT_TRUE(fast.stuck());
}

// A PWM sequence that makes the plant hunt the way the LM629's PI loop does after a move
// (sim-bench BM_Axis_ClosedLoopMoves): a PI loop on the encoder count (kp = 1000, ki = 50,
// output / 256 as the chip's top byte) moves 20 counts and then dithers across one count
// boundary at ±1..6 PWM levels, the shaft slipping in the Stribeck region and reversing.
// Recorded once on the reference plant, then replayed open loop into every plant compared
// (closed loop, round-off differences would be amplified by the count quantisation).
std::vector<PwmInput> HuntingPwm(int samples) {
  ReferencePlant plant;
  std::vector<PwmInput> pwm;
  int64_t integral = 0;
  int32_t counts = 0;
  for (int k = 0; k < samples; ++k) {
    const int32_t error = 20 - counts;
    integral = std::clamp<int64_t>(integral + error, -2000, 2000);
    const int64_t u = std::clamp<int64_t>((1000 * error + 50 * integral) / 256, -127, 127);
    pwm.push_back(Pwm(static_cast<int>(u)));
    counts = plant.Step(kSample_s, pwm.back()).encoder_counts;
  }
  return pwm;
}

TEST(Plant, OptimisedPath_SlipPathOff_BitIdenticalToReferenceImplementation) {
  // The inlined/precomputed sub-steps, the integer floor and the encoder's fast compare
  // change no arithmetic: with the (inexact) slip path off, Plant equals the implementation
  // it replaced (sim/plant_reference.cpp) to the last bit, fast path on and off.
  const std::vector<PwmInput> pwm = HuntingPwm(4000);
  for (const bool fast : {true, false}) {
    PlantParams p;
    p.whole_sample_fast_path = fast;
    Plant plant(p);
    plant.set_slip_path(false);
    ReferencePlant reference(p);
    for (size_t k = 0; k < pwm.size(); ++k) {
      const PlantOutput a = plant.Step(kSample_s, pwm[k]);
      const PlantOutput b = reference.Step(kSample_s, pwm[k]);
      ASSERT_EQ(a.encoder_counts, b.encoder_counts) << k;
      ASSERT_EQ(a.index_counts, b.index_counts) << k;
      ASSERT_EQ(plant.angle_rad(), reference.angle_rad()) << k;
      ASSERT_EQ(plant.speed_rad_per_s(), reference.speed_rad_per_s()) << k;
      ASSERT_EQ(plant.current_A(), reference.current_A()) << k;
      ASSERT_EQ(plant.voltage_V(), reference.voltage_V()) << k;
      ASSERT_EQ(plant.stuck(), reference.stuck()) << k;
    }
    EXPECT_EQ(plant.whole_sample_steps(), reference.whole_sample_steps());
  }
}

// Angle, speed and current after every sample of `pwm` on a fresh plant.
std::vector<double> StateTrace(const PlantParams& p, const std::vector<PwmInput>& pwm) {
  Plant plant(p);
  std::vector<double> trace;
  for (const PwmInput& in : pwm) {
    plant.Step(kSample_s, in);
    trace.insert(trace.end(), {plant.angle_rad(), plant.speed_rad_per_s(), plant.current_A()});
  }
  return trace;
}

std::vector<double> StateTraceInFreshThread(const PlantParams& p,
                                            const std::vector<PwmInput>& pwm) {
  std::vector<double> trace;
  std::thread thread([&] { trace = StateTrace(p, pwm); });  // empty discretisation cache
  thread.join();
  return trace;
}

TEST(Plant, DiscretisationCache_HitsBitIdenticalToComputed_KeyedByEveryInput) {
  // Plants share their discretisations per thread (Plant::Discretise). A plant served from
  // the cache must step exactly as one that computed its own (a fresh thread's cache is
  // empty), and a plant differing in any input of the discretisation must not be served
  // another's: each variant runs after the default is cached in this thread.
  const std::vector<PwmInput> pwm = HuntingPwm(1500);
  PlantParams viscous;
  viscous.motor.viscous_Nm_s_per_rad *= 1.2;  // as the experiment's friction spread does
  PlantParams drop;
  drop.bridge.drop_slope_Ohm = 0.9;
  PlantParams substeps;
  substeps.substeps_per_sample = 4;
  const std::vector<double> cached_default = StateTrace(PlantParams{}, pwm);
  for (const PlantParams& p : {PlantParams{}, viscous, drop, substeps}) {
    EXPECT_EQ(StateTrace(PlantParams{}, pwm), cached_default);  // the default stays cached
    const std::vector<double> here = StateTrace(p, pwm);
    EXPECT_EQ(here, StateTraceInFreshThread(p, pwm));
    EXPECT_EQ(here == cached_default, p == PlantParams{});
  }
}

TEST(Plant, FrictionSpread_AppliedOnceAndReproducible) {
  PlantParams p;
  p.friction_spread = 0.2;
  p.friction_seed = 5;
  const Plant a(p), b(p);
  EXPECT_TRUE(a.params() == b.params());
  EXPECT_NE(a.params().friction.coulomb_Nm, PlantParams{}.friction.coulomb_Nm);
  EXPECT_EQ(a.friction().params().coulomb_Nm, a.params().friction.coulomb_Nm);
}

}  // namespace
}  // namespace tvs::sim
