// Helpers for tests that run where vcan0/vcan1 exist (label `vcan`, run via tools/vcan-vm).
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "tests/support/subprocess.h"

namespace tvs::testsupport {

/// Starts `candump -L <iface>[,filters]` and returns once it provably receives: it sends
/// probe frames on `probe_id` (which the filters must pass) until candump prints one, then
/// discards probe lines. Lines later read with NextFrame() are the text after the interface
/// name, e.g. "123#DEADBEEF".
class Candump {
 public:
  Candump(const std::string& iface, const std::string& filters = "", uint32_t probe_id = 0x7AB);
  /// Next frame candump printed that is not a probe, or "" at timeout.
  std::string NextFrame(std::chrono::milliseconds timeout = std::chrono::seconds(5));
  /// Like NextFrame, with candump's receive timestamp in seconds (0 at timeout).
  std::string NextFrame(double* timestamp_s, std::chrono::milliseconds timeout);
  /// Skips frames until one starts with `prefix` (e.g. "585#"); "" at timeout.
  /// Skips frames until exactly `frame` appears (e.g. "705#04" after heartbeats that were
  /// already on the bus); true if it did within `timeout`.
  bool WaitFor(const std::string& frame, std::chrono::milliseconds timeout);
  std::string NextStartingWith(std::string_view prefix,
                               std::chrono::milliseconds timeout = std::chrono::seconds(5),
                               double* timestamp_s = nullptr);
  bool ready() const { return ready_; }

 private:
  std::string probe_;
  std::unique_ptr<Subprocess> proc_;
  bool ready_ = false;
};

/// `cansend iface frame`; returns its exit status.
int Cansend(const std::string& iface, const std::string& frame);

/// `<bin_dir>/tvs-gatewayd --can <iface> --node-id 1 --heartbeat-ms 0` and then `extra` (e.g.
/// {"--backend", "sim"}): node 1 without a heartbeat of its own, as the vcan tests and
/// drive-bench start the daemon.
std::vector<std::string> GatewaydArgv(const std::string& bin_dir,
                                      const std::string& iface,
                                      const std::vector<std::string>& extra);

/// `<bin_dir>/tvs-gatewayd --can <iface> --node-id <node_id> --heartbeat-ms <heartbeat_ms>` and
/// then `extra`: the daemon as a master's bus description sees it (e.g. node 7 with the EDS's
/// 1000 ms heartbeat, as in docs/masters.md).
std::vector<std::string> GatewaydArgv(const std::string& bin_dir,
                                      const std::string& iface,
                                      int node_id,
                                      int heartbeat_ms,
                                      const std::vector<std::string>& extra);

/// lm629-sim serving its line at `tty`, in a directory of its own beside the binaries: the VM's
/// /tmp is private to it and the repository (with the build directory) is writable.
///
/// Inside tools/vcan-vm's TCG guest the simulator would run 10-15 times slower than real time
/// and starve (the drive then faults 0x7500, telemetry stale), so there, when the guest's run.sh
/// exported TVS_HOST_SIM_DIR, TVS_HOST_SIM_TTYS and TVS_HOST_SIM_CLIENT (docs/vcan-vm.md),
/// StartLm629Sim runs it natively on the host through tools/vcan-vm.d/host-sim: `sim` is then
/// that stand-in (signals, output lines and exit status pass through it unchanged) and `tty` the
/// guest's virtio console (/dev/hvcK) that the sim's line reaches. Elsewhere (a laptop with
/// native vcan) lm629-sim runs here on a pty, as before.
struct Lm629SimPty {
  std::string dir;       ///< `<bin_dir>/../<name>.<pid>`, created 0700; Remove() deletes it
  std::string tty;       ///< dir + "/tty" (lm629-sim's --link), or the guest's /dev/hvcK
  std::string lag_file;  ///< lm629-sim's --lag-file: how late its timers woke it
  bool on_host = false;  ///< run on the VM's host (through host-sim), not on this machine
  std::unique_ptr<Subprocess> sim;
  /// Removes the link (lm629-sim removes it itself on a clean exit), the lag file and the
  /// directory.
  void Remove() const;
  /// Whether lm629-sim kept real time, for a failure message: "lm629-sim (on the VM's host)
  /// kept real time: its timers woke at most 0.4 ms late (p99 0.1 ms; 0 of 20000 wake-ups over
  /// 10 ms) in 12.3 s", or "... did NOT keep real time: ..." once a wake-up was 10 ms late or more
  /// (a tenth of the drive's 100 ms telemetry-stale limit). Reads lag_file (rewritten each
  /// second while it runs, and at its exit).
  std::string LagReport() const;
  /// False when LagReport() says it did not keep real time (true when nothing was measured).
  bool KeptRealTime() const;
};

/// Starts `<bin_dir>/lm629-sim --link <tty> --lag-file <lag_file>` and then `extra` (on the
/// VM's host when the guest offers it, see Lm629SimPty), and waits up to 20 s for its
/// "lm629-sim: pty" line. On failure `sim` is null and `*error` says what it printed instead.
Lm629SimPty StartLm629Sim(const std::string& bin_dir,
                          const std::string& name,
                          const std::vector<std::string>& extra,
                          std::string* error);

}  // namespace tvs::testsupport
