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

/// lm629-sim serving its pty at `tty`, in a directory of its own beside the binaries: the VM's
/// /tmp is private to it and the repository (with the build directory) is writable.
struct Lm629SimPty {
  std::string dir;  ///< `<bin_dir>/../<name>.<pid>`, created 0700; Remove() deletes it
  std::string tty;  ///< dir + "/tty", lm629-sim's --link
  std::unique_ptr<Subprocess> sim;
  /// Removes the link (lm629-sim removes it itself on a clean exit) and the directory.
  void Remove() const;
};

/// Starts `<bin_dir>/lm629-sim --link <tty>` and then `extra`, and waits up to 20 s for its
/// "lm629-sim: pty" line. On failure `sim` is null and `*error` says what it printed instead.
Lm629SimPty StartLm629Sim(const std::string& bin_dir,
                          const std::string& name,
                          const std::vector<std::string>& extra,
                          std::string* error);

}  // namespace tvs::testsupport
