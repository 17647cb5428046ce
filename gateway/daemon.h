// tvs-gatewayd's wiring: one EventLoop feeding the CANopen node from the SocketCAN bus and
// the clock, the stored-parameter file, signals and the systemd watchdog. All protocol logic
// lives in the cores (protocol/canopen); this class only moves frames and time between them
// and the kernel.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "gateway/config.h"
#include "gateway/drive/drive.h"
#include "gateway/drive/sim_axis_backend.h"
#include "gateway/event_loop.h"
#include "gateway/socketcan_bus.h"
#include "protocol/canopen/node.h"
#include "protocol/result.h"

namespace tvs::gateway {

/// Exit codes (also in --help): scripts and systemd can tell the causes apart.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;       // runtime failure of the loop itself
inline constexpr int kExitUsage = 2;         // bad command line or configuration
inline constexpr int kExitUnavailable = 69;  // CAN interface missing at start (EX_UNAVAILABLE)

class Daemon {
 public:
  /// Opens the CAN interface, builds the node, loads the stored parameters (a corrupted or
  /// foreign file is refused with a log line; defaults apply). Errors carry the exit code.
  struct StartError {
    int exit_code;
    std::string message;
  };
  static Result<std::unique_ptr<Daemon>, StartError> Create(const GatewayConfig& config);
  ~Daemon();

  /// Boot-up, then the loop until SIGINT/SIGTERM. Returns the process exit code.
  int Run();

  struct Stats {
    uint64_t frames_in = 0;
    uint64_t frames_out = 0;
    uint64_t frames_lost_bus_down = 0;  // sent while the interface was down (reported)
    uint64_t bus_errors = 0;            // CAN error frames received
    uint64_t reopens = 0;               // interface came back
  };
  const Stats& stats() const { return stats_; }

 private:
  explicit Daemon(const GatewayConfig& config);
  void Send(const protocol::CanFrame& frame);
  void OnCanEvents(uint32_t events);
  void OnDeadline();
  void ArmDeadline();
  void RefreshFilters();
  void BusFailed(const SysError& error);
  void TryReopenBus();
  Result<void, SysError> AttachBus(std::unique_ptr<SocketCanBus> bus);
  void UpdateTxInterest();
  void RunDrive(EventLoop::TimePoint now);  // backend "sim": axis + drive up to `now`

  GatewayConfig config_;
  std::unique_ptr<EventLoop> loop_;
  std::unique_ptr<SocketCanBus> bus_;
  std::unique_ptr<protocol::canopen::Node> node_;
  std::unique_ptr<SimAxisBackend> sim_;  // backend "sim" only
  std::unique_ptr<Drive> drive_;         // any motion backend
  std::vector<CanFilter> filters_;
  bool tx_interest_ = false;
  std::optional<EventLoop::TimePoint> reopen_at_;
  std::optional<EventLoop::TimePoint> watchdog_at_;
  std::chrono::microseconds watchdog_period_{0};
  Stats stats_;
};

}  // namespace tvs::gateway
