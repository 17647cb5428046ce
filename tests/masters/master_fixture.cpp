#include "tests/masters/master_fixture.h"

#include <signal.h>

#include <cstdio>
#include <cstdlib>

#include "tests/support/vcan.h"

namespace tvs::masters {

void MasterFixture::SetUp() {
  bus_ = std::make_unique<CanMaster>(kIface, kNode);
  ASSERT_TRUE(bus_->ok()) << bus_->error();
}

void MasterFixture::StartDaemon(const std::vector<std::string>& extra) {
  std::vector<std::string> args = {"--backend", "sim"};
  args.insert(args.end(), extra.begin(), extra.end());
  gw_ = std::make_unique<testsupport::Subprocess>(
      testsupport::GatewaydArgv(GW_BIN_DIR, kIface, kNode, 1000, args), /*merge_stderr=*/true);
  testsupport::Subprocess* gw = gw_.get();
  reader_ = std::thread([this, gw] {
    while (auto line = gw->ReadLine(std::chrono::hours(1))) {
      std::lock_guard lock(log_mutex_);
      if (log_.size() < 200000)
        log_ += *line + "\n";
    }
  });
  // The daemon may take long to start in the TCG guest (a Debug binary under load).
  ASSERT_TRUE(bus_->WaitFrame("707#00", 30s)) << "no boot-up frame from node 7";
}

void MasterFixture::StopDaemon() {
  if (!gw_)
    return;
  gw_->Signal(SIGTERM);
  EXPECT_EQ(gw_->Wait(20s), 0) << "daemon did not exit cleanly on SIGTERM";
  if (gw_->Wait(0ms) == std::nullopt)
    gw_->Signal(SIGKILL);
  gw_->Wait(5s);
  if (reader_.joinable())
    reader_.join();
  gw_.reset();
}

std::string MasterFixture::DaemonLog() {
  std::lock_guard lock(log_mutex_);
  return log_;
}

void MasterFixture::TearDown() {
  StopDaemon();
  if (HasFailure()) {
    std::fprintf(stderr, "tvs-gatewayd said:\n%s", DaemonLog().c_str());
    if (bus_) {
      // TVS_MASTERS_FRAMES=N prints the last N frames instead of 120 (0 = all).
      size_t keep = 120;
      if (const char* env = std::getenv("TVS_MASTERS_FRAMES"))
        keep = std::strtoul(env, nullptr, 10);
      const size_t n = bus_->log().size();
      if (keep == 0 || keep > n)
        keep = n;
      std::fprintf(stderr,
                   "last %zu frames on the bus (> = the master's; kernel drops %u):\n%s",
                   keep,
                   bus_->kernel_dropped(),
                   bus_->Describe(n - keep, keep).c_str());
    }
  }
}

}  // namespace tvs::masters
