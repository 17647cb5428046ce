// can-storm-bench: how fast does gateway::SocketCanBus take a cangen storm, next to candump
// taking the same storm, in the same run (so a noisy or emulated machine cancels out as a
// ratio). Run where vcan0 exists: `tools/vcan-vm -- build-release/bin/can-storm-bench`.
//
// Each round: cangen sends N frames as fast as the kernel accepts them; the receiver counts
// until the generator is done and the bus has been quiet for 0.5 s. Rate = frames received /
// (time of the last frame received - generator start), the same window for both receivers. Drops
// are the kernel's SO_RXQ_OVFL count (adapter) or N - lines (candump).
#include <poll.h>
#include <signal.h>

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
  const auto start = Clock::now();
  Subprocess gen(CangenArgs(iface, frames));
  Round r;
  Clock::time_point last{};
  bool done = false;
  bool marker_sent = false;
  for (;;) {
    auto ev = bus.value()->Receive();
    if (ev && ev.value()) {
      if (auto* f = std::get_if<tvs::gateway::ReceivedFrame>(&*ev.value());
          f && f->frame.len == 0) {
        break;  // the marker: it carries the final SO_RXQ_OVFL count
      }
      last = Clock::now();
      ++r.received;
      continue;
    }
    if (!done)
      done = gen.Wait(std::chrono::milliseconds(0)).has_value();
    if (done && !marker_sent && Clock::now() - last > std::chrono::milliseconds(500)) {
      // SO_RXQ_OVFL arrives only with a received frame: a zero-length marker collects the
      // drops that happened after the last storm frame was queued.
      tvs::testsupport::Cansend(iface, "321#");
      marker_sent = true;
    }
    pollfd p{bus.value()->fd(), POLLIN, 0};
    ::poll(&p, 1, 50);
  }
  r.dropped = bus.value()->kernel_dropped() - dropped0;
  r.seconds = std::chrono::duration<double>(last - start).count();
  return r;
}

// candump as a user runs it: writing to a file. Lines are counted from the file afterwards;
// the end time is when the file last grew.
Round CandumpRound(const std::string& iface, int frames) {
  const std::string out = "/tmp/can-storm-bench.candump";
  {
    // Proves candump binds quickly before the storm starts (probe frames, then discarded).
    tvs::testsupport::Candump ready(iface, "321:7FF");
  }
  Subprocess dump({"sh", "-c", "exec candump -L " + iface + ",321:7FF > " + out});
  // Wait until this candump receives: probe on the storm id with a marker payload.
  auto file_lines = [&] {
    std::ifstream in(out);
    long n = 0;
    std::string line;
    while (std::getline(in, line))
      ++n;
    return n;
  };
  while (file_lines() == 0) {
    tvs::testsupport::Cansend(iface, "321#FFFFFFFFFFFFFFFF");
    ::poll(nullptr, 0, 20);
  }
  const long probes = file_lines();
  const auto start = Clock::now();
  Subprocess gen(CangenArgs(iface, frames));
  long last_size = -1;
  auto last = Clock::now();
  bool done = false;
  for (;;) {
    ::poll(nullptr, 0, 10);
    std::ifstream in(out, std::ios::ate);
    const long size = static_cast<long>(in.tellg());
    if (size != last_size) {
      last_size = size;
      last = Clock::now();
    }
    if (!done)
      done = gen.Wait(std::chrono::milliseconds(0)).has_value();
    if (done && Clock::now() - last > std::chrono::milliseconds(500))
      break;
  }
  dump.Signal(SIGTERM);
  dump.Wait(std::chrono::seconds(2));
  Round r;
  r.received = file_lines() - probes;
  r.dropped = frames - r.received;
  r.seconds = std::chrono::duration<double>(last - start).count();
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
