#include "tests/masters/master_fixture.h"

#include <signal.h>

#include <cstdio>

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
      const size_t n = bus_->log().size();
      std::fprintf(stderr,
                   "last frames on the bus (> = the master's; kernel drops %u):\n%s",
                   bus_->kernel_dropped(),
                   bus_->Describe(n > 120 ? n - 120 : 0, 120).c_str());
    }
  }
}

}  // namespace tvs::masters
