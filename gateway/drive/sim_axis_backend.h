// SimAxisBackend: the AxisBackend over an in-process sim::SimAxis (LM629 model + plant), for
// `tvs-gatewayd --backend sim` and the drive's tests. Time is the caller's: AdvanceTo(now)
// runs the simulated axis up to `now`, executes the batches whose (modelled) arrival time has
// come, reads telemetry every Params::telemetry_period and delivers completions once their
// modelled bus + link time has passed. So a completion never arrives inside Submit(), exactly
// as with the real serial link.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <optional>
#include <utility>

#include "gateway/drive/axis.h"
#include "lm629/driver.h"
#include "sim/axis.h"

namespace tvs::gateway {

class SimAxisBackend final : public AxisBackend {
 public:
  struct Params {
    sim::SimAxis::Params axis;
    /// How often the backend reads a telemetry snapshot (the real link streams one every few
    /// ms; 2 ms keeps target-reached latency well under python canopen's 0.4 s).
    Duration telemetry_period = std::chrono::milliseconds(2);
    /// One-way latency of the modelled serial link, added before a batch runs and before its
    /// completion (and a snapshot) is seen. 1 ms ~ a USB CDC round trip half.
    Duration link_latency = std::chrono::milliseconds(1);
  };

  /// `start` is the caller's time at which the simulated chip powers up (in reset).
  SimAxisBackend(const Params& params, TimePoint start);
  SimAxisBackend(const SimAxisBackend&) = delete;
  SimAxisBackend& operator=(const SimAxisBackend&) = delete;

  /// Runs the simulation up to `now` (earlier times are ignored) and delivers every
  /// completion and event due by then.
  void AdvanceTo(TimePoint now);
  /// The next time AdvanceTo has something to do (batch, completion, telemetry).
  TimePoint NextDeadline() const;

  // ---- Fault injection (tests, demo).
  /// Link down: queued and new batches fail kLinkError, no telemetry; kLinkLost/Restored.
  void SetLinkUp(bool up);
  /// Pulses the chip's RST pin now (it forgets everything); kChipReset at the next AdvanceTo.
  void InjectChipReset();
  /// Writes an undefined command byte (3Fh), which latches the chip's command-error flag.
  void InjectCommandError();

  sim::SimAxis& axis() { return axis_; }
  /// The simulated axis time as a caller TimePoint.
  TimePoint sim_now() const;

 private:
  struct Queued {
    lm629::BusBatch batch;
    Completion done;
    TimePoint run_at;
  };
  struct Finished {
    Result<lm629::BusReply, lm629::Lm629Error> result;
    Completion done;
    TimePoint deliver_at;
  };

  void DoSubmit(const lm629::BusBatch& batch, Completion done) override;
  std::optional<AxisTelemetry> DoTelemetry() const override { return published_; }
  size_t DoPending() const override { return queue_.size() + finished_.size(); }
  AxisLinkStats DoLinkStats() const override { return stats_; }

  void RunAxisTo(TimePoint t);
  void ReadTelemetry();

  Params params_;
  TimePoint start_;
  TimePoint now_;
  sim::SimAxis axis_;
  lm629::Lm629Driver driver_;
  std::deque<Queued> queue_;
  std::deque<Finished> finished_;
  std::optional<AxisTelemetry> published_;                     // what callers see
  std::deque<std::pair<TimePoint, AxisTelemetry>> in_flight_;  // read, not yet seen
  TimePoint next_telemetry_;
  bool link_up_ = true;
  bool link_event_pending_ = false;
  bool reset_event_pending_ = false;
  uint32_t sequence_ = 0;
  AxisLinkStats stats_;
};

}  // namespace tvs::gateway
