// link-bench: serial link round-trip latency and telemetry rate through lm629-sim's pty mode
// (docs/benchmarks.md "Serial link"). For each baud rate it starts the simulator, connects a
// SerialLink, times sequential RDRP transactions (one outstanding at a time), then enables
// telemetry and counts the frames that arrive. Each latency is printed beside the wire-time
// limit (request + reply bytes × 10 / baud) and the target p99 <= 2 × wire time + 200 µs.
//
// To separate what the simulator and the client add from what the machine's scheduler adds, each
// baud rate is measured in several variants in the same run, interleaved over --rounds rounds
// so that a change of machine load hits them alike:
//  * "pty echo": a child process that answers every 11 bytes with 12 bytes through a pty, with
//    no simulation and no throttle: the physical limit of two processes and a pty here;
//  * "tick 100 us": lm629-sim --tick-us 100 --no-wire-timer (the simulator before 2026-12-14);
//  * "wire timer": lm629-sim with its default 1 ms tick and the wire timer (whose reply wake-up
//    comes --timer-lead-us early and busy-waits the rest);
//  * "wire timer, no lead": the same with --timer-lead-us 0 (the wake-up latency on the path);
//  * "wire timer + slice": the same, with both processes asking for a 100 µs EEVDF slice.
//
// Usage: link-bench [--sim PATH] [--requests N] [--rounds R] [--telemetry-ms MS]
//                   [--baud B]... [--variant NAME]... [--sim-arg ARG]...
// --baud and --variant (repeatable) restrict the table to those rows; --sim-arg passes ARG to
// every lm629-sim, e.g. `--sim-arg --trace-latency --sim-arg FILE` (docs/simulator.md).
#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <termios.h>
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
#include "gateway/posix_serial_port.h"
#include "gateway/serial_link.h"
#include "lm629/operations.h"
#include "sim/pty_mode.h"

namespace {

using namespace tvs::gateway;
using std::chrono::microseconds;
using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

struct Options {
  std::string sim;
  int requests = 2000;
  int rounds = 4;
  int telemetry_ms = 1000;
  std::vector<uint32_t> bauds = {115200u, 1000000u};  // --baud B (repeatable) replaces them
  std::vector<std::string> only;                      // --variant NAME (repeatable): only these
  std::vector<std::string> sim_args;                  // --sim-arg ARG (repeatable): to every sim
};

struct Variant {
  const char* name;
  bool echo;                      // pty echo baseline instead of lm629-sim
  std::vector<std::string> args;  // extra lm629-sim options
  int64_t slice_us;               // EEVDF slice for both processes (0: kernel default)
};

const std::vector<Variant>& Variants() {
  static const std::vector<Variant> v = {
      {"pty echo", true, {}, 0},
      {"tick 100 us", false, {"--tick-us", "100", "--no-wire-timer"}, 0},
      {"wire timer", false, {}, 0},
      {"wire timer, no lead", false, {"--timer-lead-us", "0"}, 0},
      {"wire timer + slice 100 us", false, {"--slice-us", "100"}, 100},
  };
  return v;
}

// Samples and counters of one (baud, variant) over all rounds.
struct Figures {
  std::vector<double> rtt_us;
  uint64_t retries = 0;
  uint16_t telemetry_rate_hz = 0;
  double telemetry_frames = 0;
  double telemetry_s = 0;
  uint64_t telemetry_lost = 0;
  bool failed = false;
};

// This process's EEVDF slice (tvs::sim::RequestSchedulerSlice; 0 restores the default).
void SetSlice(int64_t slice_us) {
  if (!tvs::sim::RequestSchedulerSlice(slice_us))
    std::perror("link-bench: sched_setattr");
}

pid_t StartSim(const Options& o,
               uint32_t baud,
               const std::string& link,
               const std::vector<std::string>& extra) {
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<std::string> args = {
        o.sim, "--link", link, "--baud", std::to_string(baud), "--no-reset-on-open"};
    args.insert(args.end(), extra.begin(), extra.end());
    args.insert(args.end(), o.sim_args.begin(), o.sim_args.end());
    const int null_fd = open("/dev/null", O_WRONLY);  // its pty and stats lines: not the table's
    dup2(null_fd, STDOUT_FILENO);
    dup2(null_fd, STDERR_FILENO);
    std::vector<char*> argv;
    for (std::string& a : args)
      argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(o.sim.c_str(), argv.data());
    std::perror("link-bench: exec lm629-sim");
    _exit(127);
  }
  return pid;
}

// The pty echo baseline's child: a pty whose slave is symlinked at `link`; every 11 bytes read
// from the master are answered with 12 bytes at once (an RDRP request and reply's sizes).
pid_t StartEcho(const std::string& link, int64_t slice_us) {
  const pid_t pid = fork();
  if (pid != 0)
    return pid;
  if (slice_us > 0)
    SetSlice(slice_us);
  const int master = posix_openpt(O_RDWR | O_NOCTTY);
  if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0)
    _exit(1);
  termios tio{};
  tcgetattr(master, &tio);
  cfmakeraw(&tio);
  tcsetattr(master, TCSANOW, &tio);
  if (symlink(ptsname(master), link.c_str()) != 0)
    _exit(1);
  const uint8_t reply[12] = {0x7E, 1, 0x82, 1, 0, 0, 0, 0, 0, 0, 0, 0x7E};
  size_t have = 0;
  for (;;) {
    uint8_t buffer[256];
    const ssize_t n = read(master, buffer, sizeof buffer);
    if (n <= 0) {
      if (n < 0 && errno == EIO) {  // slave not open (yet, or any more)
        pollfd p{master, POLLIN, 0};
        ::poll(&p, 1, 1);
        continue;
      }
      _exit(0);
    }
    for (have += static_cast<size_t>(n); have >= 11; have -= 11)
      (void)!write(master, reply, sizeof reply);
  }
}

double Percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  size_t rank = static_cast<size_t>(q * static_cast<double>(v.size()) + 0.999999);
  rank = std::clamp<size_t>(rank, 1, v.size());
  return v[rank - 1];
}

void WaitForLink(const std::string& link) {
  // Tool, not a core: waiting with a sleep for the child's symlink is fine here.
  for (int i = 0; i < 500 && !std::filesystem::exists(link); ++i)
    std::this_thread::sleep_for(milliseconds(10));
}

void StopChild(pid_t pid, const std::string& link) {
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  std::filesystem::remove(link);
}

void RunEcho(const Options& o, uint32_t baud, const Variant& v, int requests, Figures* f) {
  const std::string link = "/tmp/link-bench-" + std::to_string(getpid()) + "-echo";
  const pid_t child = StartEcho(link, v.slice_us);
  WaitForLink(link);
  auto port = PosixSerialPort::Open(link, baud);
  if (!port.has_value()) {
    f->failed = true;
    StopChild(child, link);
    return;
  }
  PosixSerialPort& p = *port.value();
  const uint8_t request[11] = {0x7E, 1, 2, 1, 0x10, 0x0A, 0x32, 0, 0, 0, 0x7E};
  for (int i = 0; i < requests; ++i) {
    const auto t0 = Clock::now();
    (void)p.Write(request);
    size_t got = 0;
    while (got < 12) {
      pollfd pfd{p.fd(), POLLIN, 0};
      if (::poll(&pfd, 1, 1000) <= 0)
        break;
      uint8_t buffer[64];
      auto n = p.Read(buffer);
      if (!n.has_value())
        break;
      got += n.value();
    }
    if (got < 12) {
      f->failed = true;
      break;
    }
    f->rtt_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
  }
  (void)o;
  port.value().reset();
  StopChild(child, link);
}

void RunSim(const Options& o, uint32_t baud, const Variant& v, int requests, Figures* f) {
  const std::string link =
      "/tmp/link-bench-" + std::to_string(getpid()) + "-" + std::to_string(baud);
  const pid_t sim = StartSim(o, baud, link, v.args);
  WaitForLink(link);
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
    std::fprintf(stderr, "link-bench: no handshake at %u baud (%s)\n", baud, v.name);

  for (int i = 0; ok && i < requests; ++i) {
    bool done = false;
    const auto t0 = Clock::now();
    auto submitted = client.Transact(
        0, tvs::lm629::MakeReadBatch(tvs::lm629::Lm629Command::kReadRealPosition), t0, [&](auto r) {
          done = true;
          if (r.has_value())
            f->rtt_us.push_back(
                std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
        });
    if (!submitted.has_value()) {
      ok = false;
      break;
    }
    serial.Flush();
    while (!done)
      (void)loop->RunOnce(milliseconds(50));
  }
  f->retries += client.stats().retries;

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
    f->telemetry_s += std::chrono::duration<double>(Clock::now() - t0).count();
    f->telemetry_frames += static_cast<double>(client.stats().telemetry_frames - frames0);
    f->telemetry_lost += client.stats().telemetry_lost - lost0;
  }
  if (!ok || !enabled)
    f->failed = true;
  StopChild(sim, link);
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  o.sim = (std::filesystem::read_symlink("/proc/self/exe").parent_path() / "lm629-sim").string();
  bool baud_given = false;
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
    } else if (a == "--rounds") {
      o.rounds = std::max(1, std::atoi(next().c_str()));
    } else if (a == "--telemetry-ms") {
      o.telemetry_ms = std::atoi(next().c_str());
    } else if (a == "--baud") {
      if (!baud_given)
        o.bauds.clear();
      baud_given = true;
      o.bauds.push_back(static_cast<uint32_t>(std::strtoul(next().c_str(), nullptr, 10)));
    } else if (a == "--variant") {
      o.only.push_back(next());
    } else if (a == "--sim-arg") {
      o.sim_args.push_back(next());
    } else {
      std::fprintf(stderr,
                   "usage: link-bench [--sim PATH] [--requests N] [--rounds R] "
                   "[--telemetry-ms MS] [--baud B]... [--variant NAME]... [--sim-arg ARG]...\n");
      return a == "--help" || a == "-h" ? 0 : 2;
    }
  }
  if (!std::filesystem::exists(o.sim)) {
    std::fprintf(
        stderr, "link-bench: %s not found (build lm629-sim, or pass --sim)\n", o.sim.c_str());
    return 1;
  }
  SetLogLevel(LogLevel::kWarning);
  const std::vector<uint32_t>& bauds = o.bauds;
  std::vector<Variant> variants;
  for (const Variant& v : Variants()) {
    if (o.only.empty() || std::find(o.only.begin(), o.only.end(), v.name) != o.only.end())
      variants.push_back(v);
  }
  if (variants.empty()) {
    std::fprintf(stderr, "link-bench: no variant matches --variant\n");
    return 2;
  }
  std::vector<std::vector<Figures>> figures(bauds.size(), std::vector<Figures>(variants.size()));
  const int per_round = std::max(1, o.requests / o.rounds);
  for (int round = 0; round < o.rounds; ++round) {
    for (size_t b = 0; b < bauds.size(); ++b) {
      for (size_t v = 0; v < variants.size(); ++v) {
        SetSlice(variants[v].slice_us);
        if (variants[v].echo)
          RunEcho(o, bauds[b], variants[v], per_round, &figures[b][v]);
        else
          RunSim(o, bauds[b], variants[v], per_round, &figures[b][v]);
      }
    }
  }
  SetSlice(0);
  std::printf(
      "| baud | variant | RDRP wire time | p50 | p99 | p99.9 | max | target p99 (2 x wire + 200 "
      "us) | p99 ok | retries | telemetry asked | telemetry received | lost |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  int rc = 0;
  for (size_t b = 0; b < bauds.size(); ++b) {
    // RDRP request 11 bytes + reply 12 bytes on the wire (docs/link-protocol.md golden examples).
    const double wire_us = 23.0 * 10.0 * 1e6 / bauds[b];
    const double target = 2 * wire_us + 200;
    for (size_t v = 0; v < variants.size(); ++v) {
      const Figures& f = figures[b][v];
      if (f.failed)
        rc = 1;
      const double p50 = f.rtt_us.empty() ? 0 : Percentile(f.rtt_us, 0.5);
      const double p99 = f.rtt_us.empty() ? 0 : Percentile(f.rtt_us, 0.99);
      const double p999 = f.rtt_us.empty() ? 0 : Percentile(f.rtt_us, 0.999);
      const double max = f.rtt_us.empty() ? 0 : *std::max_element(f.rtt_us.begin(), f.rtt_us.end());
      if (variants[v].echo) {
        std::printf("| %u | %s | (no wire) | %.0f us | %.0f us | %.0f us | %.0f us | | | | | | |\n",
                    bauds[b],
                    variants[v].name,
                    p50,
                    p99,
                    p999,
                    max);
        continue;
      }
      std::printf(
          "| %u | %s | %.0f us | %.0f us | %.0f us | %.0f us | %.0f us | %.0f us | %s | %llu | "
          "%u Hz | %.1f Hz | %llu |\n",
          bauds[b],
          variants[v].name,
          wire_us,
          p50,
          p99,
          p999,
          max,
          target,
          p99 <= target ? "yes" : "no",
          static_cast<unsigned long long>(f.retries),
          f.telemetry_rate_hz,
          f.telemetry_s > 0 ? f.telemetry_frames / f.telemetry_s : 0.0,
          static_cast<unsigned long long>(f.telemetry_lost));
    }
  }
  std::printf("(%zu samples per row)\n", figures[0][0].rtt_us.size());
  return rc;
}
