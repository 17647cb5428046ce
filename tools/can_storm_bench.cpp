// can-storm-bench: how fast does gateway::SocketCanBus take a cangen storm, next to candump
// taking the same storm, in the same run (so a noisy or emulated machine cancels out as a
// ratio). Run where vcan0 exists: `tools/vcan-vm -- build-release/bin/can-storm-bench`.
//
// Each round: cangen sends N frames as fast as the kernel accepts them; the receiver counts
// until the generator is done and the bus has been quiet for 0.5 s. Rate = frames received /
// (last frame time - first frame time). Drops are the kernel's SO_RXQ_OVFL count (adapter)
// or N - lines (candump).
#include <poll.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include "gateway/socketcan_bus.h"
#include "tests/support/subprocess.h"
#include "tests/support/vcan.h"

namespace {

using Clock = std::chrono::steady_clock;
using tvs::testsupport::Subprocess;

struct Round {
  long received = 0;
  long dropped = 0;
  double seconds = 0;
  double rate() const { return seconds > 0 ? received / seconds : 0; }
};

std::vector<std::string> CangenArgs(const std::string& iface, int frames) {
  return {
      "cangen", iface, "-g", "0", "-n", std::to_string(frames), "-I", "321", "-L", "8", "-D", "i"};
}

Round AdapterRound(const std::string& iface, int frames) {
  auto bus = tvs::gateway::SocketCanBus::Open(iface);
  if (!bus) {
    std::fprintf(stderr, "can-storm-bench: %s\n", bus.error().Describe().c_str());
    std::exit(1);
  }
  const tvs::gateway::CanFilter f[] = {{0x321, 0x7FF, false}};
  (void)bus.value()->SetFilters(f);
  const uint32_t dropped0 = bus.value()->kernel_dropped();
  Subprocess gen(CangenArgs(iface, frames));
  Round r;
  Clock::time_point first{}, last{};
  bool done = false;
  for (;;) {
    auto ev = bus.value()->Receive();
    if (ev && ev.value()) {
      last = Clock::now();
      if (r.received++ == 0)
        first = last;
      continue;
    }
    if (!done)
      done = gen.Wait(std::chrono::milliseconds(0)).has_value();
    if (done && Clock::now() - last > std::chrono::milliseconds(500))
      break;
    pollfd p{bus.value()->fd(), POLLIN, 0};
    ::poll(&p, 1, 50);
  }
  r.dropped = bus.value()->kernel_dropped() - dropped0;
  r.seconds = std::chrono::duration<double>(last - first).count();
  return r;
}

Round CandumpRound(const std::string& iface, int frames) {
  tvs::testsupport::Candump dump(iface, "321:7FF");  // returns once candump provably receives
  Subprocess gen(CangenArgs(iface, frames));
  Round r;
  Clock::time_point first{}, last{};
  while (!dump.NextFrame(std::chrono::milliseconds(1000)).empty()) {
    last = Clock::now();
    if (r.received++ == 0)
      first = last;
  }
  gen.Wait(std::chrono::seconds(5));
  r.dropped = frames - r.received;
  r.seconds = std::chrono::duration<double>(last - first).count();
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string iface = argc > 1 ? argv[1] : "vcan0";
  const int frames = argc > 2 ? std::atoi(argv[2]) : 100000;
  { std::ofstream("/proc/sys/net/core/netdev_max_backlog") << 100000; }
  const Round a = AdapterRound(iface, frames);
  const Round c = CandumpRound(iface, frames);
  std::printf("storm of %d frames on %s\n", frames, iface.c_str());
  std::printf("  SocketCanBus: received %ld, kernel dropped %ld, %.0f frames/s\n",
              a.received,
              a.dropped,
              a.rate());
  std::printf("  candump -L  : received %ld, missing %ld, %.0f frames/s\n",
              c.received,
              c.dropped,
              c.rate());
  std::printf("  ratio adapter/candump: %.2f\n", c.rate() > 0 ? a.rate() / c.rate() : 0.0);
  return a.received + a.dropped == frames ? 0 : 1;
}
