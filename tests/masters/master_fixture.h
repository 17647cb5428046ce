// Shared fixture of the master-conformance tests (label `vcan`, run through tools/vcan-vm):
// `tvs-gatewayd --backend sim` as node 7 on vcan0 with the EDS's 1000 ms heartbeat (the node
// a captured lely boot talks to), a CanMaster on the same bus, and the daemon's log kept
// (a reader thread drains its pipe so a log write never blocks the daemon) and printed when a
// test fails, together with the master's recording of the bus.
#pragma once

#include <gtest/gtest.h>

#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "tests/masters/can_master.h"
#include "tests/support/subprocess.h"

namespace tvs::masters {

inline constexpr char kIface[] = "vcan0";
inline constexpr uint8_t kNode = 7;
inline constexpr uint8_t kMasterNode = 1;

class MasterFixture : public ::testing::Test {
 protected:
  void SetUp() override;
  void TearDown() override;

  /// Starts the daemon (node 7, 1000 ms heartbeat, --backend sim, then `extra`) and waits for
  /// its boot-up frame 707#00.
  void StartDaemon(const std::vector<std::string>& extra = {});
  /// SIGTERM; asserts a clean exit.
  void StopDaemon();
  /// The daemon's output so far.
  std::string DaemonLog();

  std::unique_ptr<CanMaster> bus_;

 private:
  std::unique_ptr<testsupport::Subprocess> gw_;
  std::thread reader_;
  std::mutex log_mutex_;
  std::string log_;
};

}  // namespace tvs::masters
