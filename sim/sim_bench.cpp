// sim-bench: how fast one simulated axis runs on one core (docs/benchmarks.md "Simulator").
// One benchmark iteration = one 256 µs LM629 sample. Counters:
//   realtime_factor  simulated seconds per CPU second (target ≥ 10,000)
//   ns_per_sample    CPU ns per sample (10,000× real time = 25.6 ns)
// The axis benchmarks run twice: /0 with the plant's slip path off (the sub-stepped model it
// replaces, Plant::set_slip_path), /1 with it on (the default), for before/after in one run.
// CPU time, not wall time, because the build machines are shared and loaded.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <random>
#include <vector>

#include "lm629/driver.h"
#include "lm629/units.h"
#include "sim/axis.h"
#include "sim/experiment.h"
#include "sim/lm629_chip.h"
#include "sim/plant.h"

namespace {

using tvs::sim::SimAxis;

constexpr double kSample_s = 256e-6;

void SetCounters(benchmark::State& state) {
  const double samples = static_cast<double>(state.iterations());
  state.counters["realtime_factor"] =
      benchmark::Counter(samples * kSample_s, benchmark::Counter::kIsRate);
  state.counters["ns_per_sample"] =
      benchmark::Counter(samples * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// fast_path_share: samples on the plant's exact whole-sample path; slip_share: samples that
// used a slip segment (Plant::set_slip_path). The rest is sub-stepped throughout.
void SetPlantCounters(benchmark::State& state, const SimAxis& axis) {
  const double samples = static_cast<double>(axis.chip().samples());
  state.counters["fast_path_share"] =
      static_cast<double>(axis.plant().whole_sample_steps()) / samples;
  state.counters["slip_share"] = static_cast<double>(axis.plant().slip_sample_steps()) / samples;
}

// The experiment's workload: the PI(D) filter of the trajectory runs, moves of ±1 rev at the
// physically consistent 3900 rev/s² and 27 rev/s, a new move every 0.5 s (2048 samples), so
// the axis accelerates, cruises, brakes, settles and sits in stiction in realistic shares.
// The host transactions of each move (through the real driver) are included.
void BM_Axis_ClosedLoopMoves(benchmark::State& state) {
  SimAxis axis;
  axis.plant().set_slip_path(state.range(0) != 0);
  tvs::lm629::Lm629Driver driver(axis.port());
  if (!driver.Reset().has_value()) {
    state.SkipWithError("driver reset failed");
    return;
  }
  tvs::lm629::FilterParams filter;
  filter.kp = 1000;
  filter.ki = 50;
  filter.kd = 1000;
  filter.il = 2000;
  const auto units = tvs::lm629::UnitConverter::Create(8'000'000, 4096);
  const uint32_t a_word = *units->AccelerationWordFromRadPerS2(3900.0 * 6.283185307179586);
  const uint32_t v_word = *units->VelocityWordFromRadPerS(27.0 * 6.283185307179586);
  if (!driver.LoadAndUpdateFilter(filter).has_value()) {
    state.SkipWithError("filter load failed");
    return;
  }
  int64_t k = 0;
  int32_t target = 4096;
  for (auto _ : state) {
    if ((k++ & 2047) == 0) {
      (void)driver.MoveTo(a_word, v_word, target, tvs::lm629::Reference::kAbsolute);
      target = -target;
    }
    axis.StepSample();
  }
  benchmark::DoNotOptimize(axis.plant().angle_rad());
  SetCounters(state);
  SetPlantCounters(state, axis);
}
BENCHMARK(BM_Axis_ClosedLoopMoves)->Arg(0)->Arg(1);

// The P step baseline's workload: kp = 40, steps of ±90°, one every 0.25 s.
void BM_Axis_StepResponse(benchmark::State& state) {
  SimAxis axis;
  axis.plant().set_slip_path(state.range(0) != 0);
  tvs::lm629::Lm629Driver driver(axis.port());
  if (!driver.Reset().has_value()) {
    state.SkipWithError("driver reset failed");
    return;
  }
  tvs::lm629::FilterParams filter;
  filter.kp = 40;
  (void)driver.LoadAndUpdateFilter(filter);
  int64_t k = 0;
  int32_t target = 1024;
  for (auto _ : state) {
    if ((k++ & 1023) == 0) {
      (void)driver.MoveTo(0x3FFFFFFF, 0x3FFFFFFF, target, tvs::lm629::Reference::kAbsolute);
      target = -target;
    }
    axis.StepSample();
  }
  benchmark::DoNotOptimize(axis.plant().angle_rad());
  SetCounters(state);
  SetPlantCounters(state, axis);
}
BENCHMARK(BM_Axis_StepResponse)->Arg(0)->Arg(1);

// Plant alone with a random PWM every sample (the plant's worst realistic case: few samples
// can take the whole-sample fast path).
void BM_Plant_RandomPwm(benchmark::State& state) {
  tvs::sim::Plant plant;
  plant.set_slip_path(state.range(0) != 0);
  std::mt19937 rng(1);
  for (auto _ : state) {
    const int m = static_cast<int>(rng() % 255) - 127;
    plant.Step(kSample_s, tvs::sim::PwmInput{false, m < 0, static_cast<uint8_t>(m < 0 ? -m : m)});
  }
  benchmark::DoNotOptimize(plant.angle_rad());
  SetCounters(state);
}
BENCHMARK(BM_Plant_RandomPwm)->Arg(0)->Arg(1);

// Chip alone in a closed loop with a one-line integrator plant (as the chip's own figure).
void BM_Chip_IntegratorLoop(benchmark::State& state) {
  SimAxis axis;  // only for a ready, filter-loaded chip behind the driver
  tvs::lm629::Lm629Driver driver(axis.port());
  (void)driver.Reset();
  tvs::lm629::FilterParams filter;
  filter.kp = 256;
  (void)driver.LoadAndUpdateFilter(filter);
  (void)driver.RunVelocity(0x1000, 0x50000, tvs::lm629::Direction::kForward);
  tvs::sim::Lm629Chip& chip = axis.chip();
  int32_t counts = 0;
  for (auto _ : state) {
    chip.SetEncoder({counts, false, 0});
    chip.Step();
    counts += chip.output().SignedMagnitude() / 16;
  }
  benchmark::DoNotOptimize(counts);
  SetCounters(state);
}
BENCHMARK(BM_Chip_IntegratorLoop);

// The paper's experiment as `lm629-sim experiment` runs it by default, one series per
// argument: /0 the P step series, /1 the trajectory series at the paper's 26 rev/s², /2 at the
// consistent 3900 rev/s² (5 runs × 5 moves each; a fresh axis, driver reset and filter load per
// move, all included). One iteration is one whole series; realtime_factor is its simulated
// time per CPU second, the simulated time being the moves' records (STT byte to the end of the
// settle window, the trace length), measured once before the timed loop.
void BM_Experiment(benchmark::State& state) {
  tvs::sim::ExperimentConfig config;
  tvs::sim::MoveMode mode = tvs::sim::MoveMode::kTrajectory;
  if (state.range(0) == 0) {
    mode = tvs::sim::MoveMode::kStep;
  } else {
    config.acceleration_rev_per_s2 = state.range(0) == 1
                                         ? tvs::sim::kPaperAccelerationRevPerS2
                                         : tvs::sim::kConsistentAccelerationRevPerS2;
  }
  config.record_traces = true;
  const auto traced = tvs::sim::RunSeries(config, mode);
  if (!traced.has_value()) {
    state.SkipWithError("experiment series failed");
    return;
  }
  double samples_per_series = 0.0;
  for (const tvs::sim::MoveResult& r : *traced) {
    samples_per_series += static_cast<double>(r.trace.size());
  }
  config.record_traces = false;  // as lm629-sim experiment without --csv/--plot
  for (auto _ : state) {
    auto results = tvs::sim::RunSeries(config, mode);
    benchmark::DoNotOptimize(results);
  }
  const double samples = samples_per_series * static_cast<double>(state.iterations());
  state.counters["realtime_factor"] =
      benchmark::Counter(samples * kSample_s, benchmark::Counter::kIsRate);
  state.counters["ns_per_sample"] =
      benchmark::Counter(samples * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["simulated_s"] = samples_per_series * kSample_s;
}
BENCHMARK(BM_Experiment)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
