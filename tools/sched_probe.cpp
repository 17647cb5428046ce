// sched-probe: how late this machine runs a thread that asked to be woken. One thread per CPU,
// pinned, SCHED_FIFO if allowed, sleeps 200 µs (absolute deadlines) over and over and records
// how late each wake-up came. Nothing of ours runs meanwhile, so what it reports is the floor
// under every latency benchmark here: a wake-up 1-4 ms late is the machine (a virtual CPU the
// host did not run), not code (docs/benchmarks.md "Set-point latency").
//
// Usage: sched-probe [--seconds S] [--period-us P]
#include <pthread.h>
#include <sched.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <thread>
#include <vector>

namespace {

int64_t Now() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

struct Result {
  int cpu = 0;
  bool fifo = false;
  std::vector<int64_t> late_ns;
};

void Probe(Result* r, double seconds, int64_t period_ns) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(r->cpu, &set);
  pthread_setaffinity_np(pthread_self(), sizeof set, &set);
  sched_param sp{};
  sp.sched_priority = 60;
  r->fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
  const int64_t end = Now() + static_cast<int64_t>(seconds * 1e9);
  int64_t deadline = Now();
  while (deadline < end) {
    deadline += period_ns;
    timespec ts{};
    ts.tv_sec = deadline / 1'000'000'000;
    ts.tv_nsec = deadline % 1'000'000'000;
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    const int64_t now = Now();
    r->late_ns.push_back(now - deadline);
    deadline = std::max(deadline, now);  // a long stall does not turn into a burst
  }
}

double Quantile(std::vector<int64_t> v, double q) {
  if (v.empty())
    return 0;
  std::sort(v.begin(), v.end());
  return static_cast<double>(v[std::min(v.size() - 1, static_cast<size_t>(q * v.size()))]) / 1e3;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 10;
  int64_t period_us = 200;
  CLI::App app{"sched-probe: timer wake-up lateness per CPU (the machine's latency floor)"};
  app.add_option("--seconds", seconds, "how long")->check(CLI::Range(0.1, 3600.0));
  app.add_option("--period-us", period_us, "sleep per wake-up")->check(CLI::Range(50, 100000));
  CLI11_PARSE(app, argc, argv);
  const int cpus = static_cast<int>(std::max(1L, sysconf(_SC_NPROCESSORS_ONLN)));
  std::vector<Result> results(static_cast<size_t>(cpus));
  std::vector<std::thread> threads;
  for (int c = 0; c < cpus; ++c) {
    results[static_cast<size_t>(c)].cpu = c;
    threads.emplace_back(Probe, &results[static_cast<size_t>(c)], seconds, period_us * 1000);
  }
  for (auto& t : threads)
    t.join();
  std::printf(
      "| CPU | policy | wake-ups | p50 | p99 | p99.9 | max | > 300 us | > 1 ms |\n"
      "|---|---|---|---|---|---|---|---|---|\n");
  for (const Result& r : results) {
    const auto over = [&](int64_t ns) {
      return std::count_if(r.late_ns.begin(), r.late_ns.end(), [&](int64_t x) { return x > ns; });
    };
    std::printf("| %d | %s | %zu | %.0f us | %.0f us | %.0f us | %.0f us | %ld | %ld |\n",
                r.cpu,
                r.fifo ? "FIFO 60" : "OTHER",
                r.late_ns.size(),
                Quantile(r.late_ns, 0.5),
                Quantile(r.late_ns, 0.99),
                Quantile(r.late_ns, 0.999),
                Quantile(r.late_ns, 1.0),
                static_cast<long>(over(300'000)),
                static_cast<long>(over(1'000'000)));
  }
  return 0;
}
