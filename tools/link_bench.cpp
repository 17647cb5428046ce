// link-bench: serial link round-trip latency and telemetry rate through lm629-sim's pty mode
// (docs/benchmarks.md "Serial link"). For each baud rate it starts the simulator, connects a
// SerialLink, times sequential RDRP transactions (one outstanding at a time), then enables
// telemetry and counts the frames that arrive. Each latency is printed beside the wire-time
// limit (request + reply bytes × 10 / baud) and the target p99 <= 2 × wire time + 200 µs.
//
// Usage: link-bench [--sim PATH] [--requests N] [--telemetry-ms MS] [--tick-us US]
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "gateway/event_loop.h"
#include "gateway/log.h"
#include "gateway/serial_link.h"
#include "lm629/operations.h"

namespace {

using namespace tvs::gateway;
using std::chrono::microseconds;
using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

struct Options {
  std::string sim;
  int requests = 1000;
  int telemetry_ms = 2000;
  int tick_us = 100;
};

struct Figures {
  uint32_t baud = 0;
  double wire_us = 0;
  double p50_us = 0;
  double p99_us = 0;
  double max_us = 0;
  uint16_t telemetry_rate_hz = 0;
  double telemetry_received_hz = 0;
  uint64_t telemetry_lost = 0;
  uint64_t retries = 0;
};

pid_t StartSim(const Options& o, uint32_t baud, const std::string& link) {
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string b = std::to_string(baud);
    const std::string tick = std::to_string(o.tick_us);
    execl(o.sim.c_str(),
          o.sim.c_str(),
          "--link",
          link.c_str(),
          "--baud",
          b.c_str(),
          "--tick-us",
          tick.c_str(),
          "--no-reset-on-open",
          static_cast<char*>(nullptr));
    std::perror("link-bench: exec lm629-sim");
    _exit(127);
  }
  return pid;
}

double Percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  size_t rank = static_cast<size_t>(q * static_cast<double>(v.size()) + 0.999999);
  rank = std::clamp<size_t>(rank, 1, v.size());
  return v[rank - 1];
}

bool RunOne(const Options& o, uint32_t baud, Figures* f) {
  const std::string link =
      "/tmp/link-bench-" + std::to_string(getpid()) + "-" + std::to_string(baud);
  const pid_t sim = StartSim(o, baud, link);
  // Tool, not a core: waiting with a sleep for the simulator's symlink is fine here.
  for (int i = 0; i < 500 && !std::filesystem::exists(link); ++i)
    std::this_thread::sleep_for(milliseconds(10));
  auto loop = EventLoop::Create().value();
  SerialLinkConfig config;
  config.path = link;
  config.baud = baud;
  config.reset_on_open = false;
  config.manage_loop_deadline = true;
  SerialLink serial(*loop, config);
  serial.Start();
  LinkClient& client = serial.client();
  const auto give_up = Clock::now() + std::chrono::seconds(10);
  while (client.state() != LinkState::kReady && Clock::now() < give_up)
    (void)loop->RunOnce(milliseconds(5));
  bool ok = client.state() == LinkState::kReady;
  if (!ok)
    std::fprintf(stderr, "link-bench: no handshake at %u baud\n", baud);

  f->baud = baud;
  // RDRP request 11 bytes + reply 12 bytes on the wire (docs/link-protocol.md golden examples).
  f->wire_us = 23.0 * 10.0 * 1e6 / baud;
  std::vector<double> rtt_us;
  for (int i = 0; ok && i < o.requests; ++i) {
    bool done = false;
    const auto t0 = Clock::now();
    auto submitted = client.Transact(
        0, tvs::lm629::MakeReadBatch(tvs::lm629::Lm629Command::kReadRealPosition), t0, [&](auto r) {
          done = true;
          if (r.has_value())
            rtt_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
        });
    if (!submitted.has_value()) {
      ok = false;
      break;
    }
    serial.Flush();
    while (!done)
      (void)loop->RunOnce(milliseconds(50));
  }
  if (!rtt_us.empty()) {
    f->p50_us = Percentile(rtt_us, 0.5);
    f->p99_us = Percentile(rtt_us, 0.99);
    f->max_us = *std::max_element(rtt_us.begin(), rtt_us.end());
  }
  f->retries = client.stats().retries;

  // Telemetry: as fast as the line allows for one chip (1 kHz at 1 Mbaud; at 115200 a one-chip
  // frame is 29 B = 2.5 ms, so 200 Hz keeps it at half the line).
  f->telemetry_rate_hz = baud >= 1000000 ? 1000 : 200;
  bool enabled = false;
  if (ok) {
    (void)client.SetTelemetry(
        true, f->telemetry_rate_hz, Clock::now(), [&](auto r) { enabled = r.has_value(); });
    serial.Flush();
    const auto until = Clock::now() + milliseconds(200);
    while (!enabled && Clock::now() < until)
      (void)loop->RunOnce(milliseconds(5));
    const uint64_t frames0 = client.stats().telemetry_frames;
    const uint64_t lost0 = client.stats().telemetry_lost;
    const auto t0 = Clock::now();
    const auto end = t0 + milliseconds(o.telemetry_ms);
    while (Clock::now() < end)
      (void)loop->RunOnce(milliseconds(5));
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    f->telemetry_received_hz = static_cast<double>(client.stats().telemetry_frames - frames0) / s;
    f->telemetry_lost = client.stats().telemetry_lost - lost0;
  }
  kill(sim, SIGTERM);
  int status = 0;
  waitpid(sim, &status, 0);
  return ok && enabled;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  o.sim = (std::filesystem::read_symlink("/proc/self/exe").parent_path() / "lm629-sim").string();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "link-bench: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--sim") {
      o.sim = next();
    } else if (a == "--requests") {
      o.requests = std::atoi(next().c_str());
    } else if (a == "--telemetry-ms") {
      o.telemetry_ms = std::atoi(next().c_str());
    } else if (a == "--tick-us") {
      o.tick_us = std::atoi(next().c_str());
    } else {
      std::fprintf(stderr,
                   "usage: link-bench [--sim PATH] [--requests N] [--telemetry-ms MS] "
                   "[--tick-us US]\n");
      return a == "--help" || a == "-h" ? 0 : 2;
    }
  }
  if (!std::filesystem::exists(o.sim)) {
    std::fprintf(
        stderr, "link-bench: %s not found (build lm629-sim, or pass --sim)\n", o.sim.c_str());
    return 1;
  }
  SetLogLevel(LogLevel::kWarning);
  std::printf(
      "| baud | RDRP wire time | p50 | p99 | max | target p99 (2 x wire + 200 us) | "
      "p99 ok | retries | telemetry asked | telemetry received | lost |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  int rc = 0;
  for (uint32_t baud : {115200u, 1000000u}) {
    Figures f;
    if (!RunOne(o, baud, &f))
      rc = 1;
    const double target = 2 * f.wire_us + 200;
    std::printf(
        "| %u | %.0f us | %.0f us | %.0f us | %.0f us | %.0f us | %s | %llu | %u Hz | "
        "%.1f Hz | %llu |\n",
        f.baud,
        f.wire_us,
        f.p50_us,
        f.p99_us,
        f.max_us,
        target,
        f.p99_us <= target ? "yes" : "no",
        static_cast<unsigned long long>(f.retries),
        f.telemetry_rate_hz,
        f.telemetry_received_hz,
        static_cast<unsigned long long>(f.telemetry_lost));
    std::fflush(stdout);
  }
  return rc;
}
