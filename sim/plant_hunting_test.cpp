// The plant's slip path (Plant::set_slip_path) against the physics it approximates, on the
// workload it exists for: the LM629's PI(D) loop hunting across a count boundary after a move
// (sim-bench BM_Axis_ClosedLoopMoves). It needs the real chip and driver, hence its own binary
// (sim_plant_hunting_test, gw_sim_axis).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "lm629/driver.h"
#include "lm629/units.h"
#include "sim/axis.h"
#include "sim/plant.h"
#include "sim/plant_reference.h"

namespace tvs::sim {
namespace {

constexpr double kSample_s = 256e-6;
constexpr double kCount_rad = 2.0 * std::numbers::pi / 4096;

struct Error {
  double angle_rad = 0.0, speed_rad_per_s = 0.0, current_A = 0.0;
  double sum_speed = 0.0;
  template <typename P>
  void Add(const P& p, const AxisSample& truth) {
    angle_rad = std::max(angle_rad, std::abs(p.angle_rad() - truth.angle_rad));
    const double speed = std::abs(p.speed_rad_per_s() - truth.speed_rad_per_s);
    speed_rad_per_s = std::max(speed_rad_per_s, speed);
    sum_speed += speed;
    current_A = std::max(current_A, std::abs(p.current_A() - truth.current_A));
  }
};

TEST(PlantSlipPath, Hunting_OneSampleErrorAgainstFineReference_NoWorseThanSubSteps) {
  // The truth: an axis whose plant takes 256 sub-steps per sample (no fast paths), driven by
  // the chip's PI(D) 1000/50/1000 through the real driver, moving one turn (4096 counts) and then
  // hunting. From its state at every sample, one sample of the slip path and one of the 8-sub-step
  // model it replaces are compared with the truth's next state (local, one-sample error: over
  // many samples two models of a hunting shaft drift apart whichever is better).
  SimAxis::Params params;
  params.plant.whole_sample_fast_path = false;
  params.plant.substeps_per_sample = 256;
  SimAxis axis(params);
  lm629::Lm629Driver driver(axis.port());
  ASSERT_TRUE(driver.Reset().has_value());
  lm629::FilterParams filter;
  filter.kp = 1000;
  filter.ki = 50;
  filter.kd = 1000;
  filter.il = 2000;
  ASSERT_TRUE(driver.LoadAndUpdateFilter(filter).has_value());
  const auto units = lm629::UnitConverter::Create(8'000'000, 4096);
  const uint32_t a_word = *units->AccelerationWordFromRadPerS2(3900.0 * 2 * std::numbers::pi);
  const uint32_t v_word = *units->VelocityWordFromRadPerS(27.0 * 2 * std::numbers::pi);
  ASSERT_TRUE(driver.MoveTo(a_word, v_word, 4096, lm629::Reference::kAbsolute).has_value());

  Plant slip;  // defaults: fast path and slip path on
  PlantParams sub_params;
  sub_params.whole_sample_fast_path = false;
  ReferencePlant substeps(sub_params);
  Error slip_error, substeps_error;
  int samples = 0, slip_samples = 0;
  AxisSample previous{};
  bool have_previous = false;
  axis.set_sample_hook([&](const AxisSample& s) {
    if (have_previous && s.sample_index > 400) {  // after the move (~300 samples): hunting
      const PwmInput pwm{s.motor_off,
                         s.pwm_signed_magnitude < 0,
                         static_cast<uint8_t>(std::abs(s.pwm_signed_magnitude))};
      slip.SetState(previous.current_A, previous.speed_rad_per_s, previous.angle_rad);
      substeps.SetState(previous.current_A, previous.speed_rad_per_s, previous.angle_rad);
      const int64_t before = slip.slip_sample_steps();
      slip.Step(kSample_s, pwm);
      substeps.Step(kSample_s, pwm);
      slip_samples += slip.slip_sample_steps() != before ? 1 : 0;
      ++samples;
      slip_error.Add(slip, s);
      substeps_error.Add(substeps, s);
    }
    previous = s;
    have_previous = true;
  });
  axis.StepSamples(2400);

  std::printf(
      "slip path: %d of %d samples; max one-sample error vs 256 sub-steps: slip %.3g rad "
      "%.3g rad/s %.3g A (mean |dw| %.3g), 8 sub-steps %.3g rad %.3g rad/s %.3g A (mean %.3g)\n",
      slip_samples,
      samples,
      slip_error.angle_rad,
      slip_error.speed_rad_per_s,
      slip_error.current_A,
      slip_error.sum_speed / samples,
      substeps_error.angle_rad,
      substeps_error.speed_rad_per_s,
      substeps_error.current_A,
      substeps_error.sum_speed / samples);
  // The workload is the one the slip path is for.
  EXPECT_GT(slip_samples, samples / 2);
  // Tolerance (measured: slip 3.56e-6 rad, 0.037 rad/s, 3.93e-4 A, mean 0.0051 rad/s;
  // 8 sub-steps 3.58e-6 rad, 0.033 rad/s, 3.93e-4 A, mean 0.0039 rad/s): angle and current
  // as good as the sub-steps, speed within 1.25× at worst and 1.5× on average. In counts, the
  // angle error per sample is 0.002 counts.
  EXPECT_LT(slip_error.angle_rad, 1.1 * substeps_error.angle_rad + 1e-9);
  EXPECT_LT(slip_error.angle_rad, 0.01 * kCount_rad);
  EXPECT_LT(slip_error.current_A, 1.1 * substeps_error.current_A + 1e-6);
  EXPECT_LT(slip_error.speed_rad_per_s, 1.25 * substeps_error.speed_rad_per_s);
  EXPECT_LT(slip_error.sum_speed, 1.5 * substeps_error.sum_speed);
}

}  // namespace
}  // namespace tvs::sim
