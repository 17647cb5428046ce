// sim-backend-bench: what one SimAxisBackend::AdvanceTo costs, the work a CAN frame can wait
// behind in `tvs-gatewayd --backend sim` (docs/cia402.md "Simulated backend timing"). Counter
// `realtime_factor` = simulated seconds per CPU second; with Params::max_run_per_advance the
// worst call runs 2 ms of simulated time, so 2 ms / realtime_factor is the longest a frame
// waits for the simulation. Run the Debug binary (the build the vcan tests use) and the
// RelWithDebInfo one; inside tools/vcan-vm for the qemu TCG figure.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdint>

#include "gateway/drive/sim_axis_backend.h"
#include "lm629/operations.h"

namespace tvs::gateway {
namespace {

using std::chrono::milliseconds;

// AdvanceTo in steps of state.range(0) ms with the chip idle (motor off after its reset)
// and a status batch every 10 ms, unbounded so that each call runs its whole step.
void BM_AdvanceTo(benchmark::State& state) {
  SimAxisBackend::Params params;
  params.max_run_per_advance = Duration::max();
  params.max_lag = Duration::max();
  const TimePoint t0{};
  SimAxisBackend axis(params, t0);
  const int64_t step_ms = state.range(0);
  int64_t t_ms = 5;
  axis.AdvanceTo(t0 + milliseconds(t_ms));
  int64_t next_batch_ms = t_ms;
  for (auto _ : state) {
    t_ms += step_ms;
    if (t_ms >= next_batch_ms) {
      axis.Submit(lm629::MakeReadStatusBatch(), [](Result<lm629::BusReply, lm629::Lm629Error>) {});
      next_batch_ms = t_ms + 10;
    }
    axis.AdvanceTo(t0 + milliseconds(t_ms));
  }
  state.counters["realtime_factor"] = benchmark::Counter(
      static_cast<double>(state.iterations() * step_ms) / 1000.0, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_AdvanceTo)->Arg(1)->Arg(2)->Arg(10)->Arg(100);

}  // namespace
}  // namespace tvs::gateway

BENCHMARK_MAIN();
