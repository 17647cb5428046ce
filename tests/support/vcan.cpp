#include "tests/support/vcan.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>

namespace tvs::testsupport {
namespace {

// "(1702579200.123456) vcan0 123#DEADBEEF" -> "123#DEADBEEF".
std::string FrameText(const std::string& line) {
  const size_t last_space = line.rfind(' ');
  return last_space == std::string::npos ? line : line.substr(last_space + 1);
}

}  // namespace

Candump::Candump(const std::string& iface, const std::string& filters, uint32_t probe_id) {
  char probe[16];
  std::snprintf(probe, sizeof probe, "%03X#", probe_id);
  probe_ = probe;
  std::string arg = iface;
  if (!filters.empty()) {
    char f[24];
    std::snprintf(f, sizeof f, ",%03X:7FF", probe_id);
    arg += "," + filters + f;
  }
  // -r: a 4 MiB socket receive buffer (SO_RCVBUFFORCE as root in the VM), so candump itself
  // does not drop frames in bursts while the test reads its pipe (at 1 kHz SYNC + TPDO in the
  // TCG guest the default buffer lost up to 30 % of the TPDOs).
  proc_ =
      std::make_unique<Subprocess>(std::vector<std::string>{"candump", "-L", "-r", "4194304", arg});
  for (int attempt = 0; attempt < 200 && !ready_; ++attempt) {
    Cansend(iface, probe_);
    while (auto line = proc_->ReadLine(std::chrono::milliseconds(50))) {
      if (FrameText(*line) == probe_)
        ready_ = true;
    }
  }
}

std::string Candump::NextFrame(std::chrono::milliseconds timeout) {
  return NextFrame(nullptr, timeout);
}

bool Candump::WaitFor(const std::string& frame, std::chrono::milliseconds timeout) {
  const std::string_view id = std::string_view(frame).substr(0, frame.find('#') + 1);
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0)
      return false;
    const std::string got = NextStartingWith(id, left);
    if (got.empty())
      return false;
    if (got == frame)
      return true;
  }
}

std::string Candump::NextStartingWith(std::string_view prefix,
                                      std::chrono::milliseconds timeout,
                                      double* timestamp_s) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0)
      return "";
    std::string frame = NextFrame(timestamp_s, left);
    if (frame.empty())
      return "";
    if (frame.rfind(prefix, 0) == 0)
      return frame;
  }
}

std::string Candump::NextFrame(double* timestamp_s, std::chrono::milliseconds timeout) {
  if (timestamp_s)
    *timestamp_s = 0;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0)
      return "";
    auto line = proc_->ReadLine(left);
    if (!line)
      return "";
    const std::string text = FrameText(*line);
    if (text == probe_)
      continue;
    // candump -L: "(1702579200.123456) vcan0 123#DEADBEEF"
    if (timestamp_s && line->size() > 2 && (*line)[0] == '(') {
      *timestamp_s = std::strtod(line->c_str() + 1, nullptr);
    }
    return text;
  }
}

int Cansend(const std::string& iface, const std::string& frame) {
  return RunCommand({"cansend", iface, frame}, std::chrono::seconds(10));
}

std::vector<std::string> GatewaydArgv(const std::string& bin_dir,
                                      const std::string& iface,
                                      const std::vector<std::string>& extra) {
  std::vector<std::string> argv = {
      bin_dir + "/tvs-gatewayd", "--can", iface, "--node-id", "1", "--heartbeat-ms", "0"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  return argv;
}

std::vector<std::string> GatewaydArgv(const std::string& bin_dir,
                                      const std::string& iface,
                                      int node_id,
                                      int heartbeat_ms,
                                      const std::vector<std::string>& extra) {
  std::vector<std::string> argv = {bin_dir + "/tvs-gatewayd",
                                   "--can",
                                   iface,
                                   "--node-id",
                                   std::to_string(node_id),
                                   "--heartbeat-ms",
                                   std::to_string(heartbeat_ms)};
  argv.insert(argv.end(), extra.begin(), extra.end());
  return argv;
}

void Lm629SimPty::Remove() const {
  if (!on_host) {
    ::unlink(tty.c_str());  // never the guest's /dev/hvcK
    ::unlink(lag_file.c_str());
    ::unlink((lag_file + ".tmp").c_str());
  }
  ::rmdir(dir.c_str());
}

namespace {

// lm629-sim's --lag-file line: "wake-ups N, late max X us, p99 Y us, over 10 ms M; wall S s".
struct Lag {
  bool valid = false;
  unsigned long long wakeups = 0, over_10ms = 0;
  long long max_us = 0, p99_us = 0;
  double wall_s = 0;
};

Lag ReadLag(const std::string& path) {
  Lag lag;
  std::FILE* f = std::fopen(path.c_str(), "r");
  if (f == nullptr)
    return lag;
  lag.valid = std::fscanf(f,
                          "wake-ups %llu, late max %lld us, p99 %lld us, over 10 ms %llu; wall %lf",
                          &lag.wakeups,
                          &lag.max_us,
                          &lag.p99_us,
                          &lag.over_10ms,
                          &lag.wall_s) == 5;
  std::fclose(f);
  return lag;
}

constexpr long long kRealTimeLimitUs = 10'000;  // a tenth of the 100 ms telemetry-stale limit

}  // namespace

bool Lm629SimPty::KeptRealTime() const {
  const Lag lag = ReadLag(lag_file);
  return !lag.valid || lag.max_us < kRealTimeLimitUs;
}

std::string Lm629SimPty::LagReport() const {
  const std::string who = on_host ? "lm629-sim (on the VM's host)" : "lm629-sim (on this machine)";
  const Lag lag = ReadLag(lag_file);
  if (!lag.valid)
    return who + ": no lag figures in " + lag_file;
  char text[320];
  std::snprintf(text,
                sizeof text,
                "%s %s: its timers woke at most %.1f ms late (p99 %.2f ms; %llu of %llu wake-ups "
                "over 10 ms) in %.1f s%s",
                who.c_str(),
                lag.max_us < kRealTimeLimitUs ? "kept real time" : "did NOT keep real time",
                static_cast<double>(lag.max_us) / 1000.0,
                static_cast<double>(lag.p99_us) / 1000.0,
                lag.over_10ms,
                lag.wakeups,
                lag.wall_s,
                lag.max_us < kRealTimeLimitUs
                    ? ""
                    : "; its replies and telemetry were late by as much, and the drive faults "
                      "0x7500 when telemetry is 100 ms stale");
  return text;
}

Lm629SimPty StartLm629Sim(const std::string& bin_dir,
                          const std::string& name,
                          const std::vector<std::string>& extra,
                          std::string* error) {
  Lm629SimPty p;
  p.dir = bin_dir + "/../" + name + "." + std::to_string(::getpid());
  ::mkdir(p.dir.c_str(), 0700);
  p.tty = p.dir + "/tty";
  p.lag_file = p.dir + "/lag";
  const char* host_dir = std::getenv("TVS_HOST_SIM_DIR");
  const char* host_ttys = std::getenv("TVS_HOST_SIM_TTYS");
  const char* client = std::getenv("TVS_HOST_SIM_CLIENT");
  p.on_host = host_dir != nullptr && *host_dir != '\0' && host_ttys != nullptr &&
              *host_ttys != '\0' && client != nullptr && *client != '\0';
  std::vector<std::string> argv;
  if (p.on_host) {
    // host-sim adds --link and --lag-file on the host and says first which tty and lag file.
    argv = {"bash", client, bin_dir + "/lm629-sim"};
  } else {
    argv = {bin_dir + "/lm629-sim", "--link", p.tty, "--lag-file", p.lag_file};
  }
  argv.insert(argv.end(), extra.begin(), extra.end());
  p.sim = std::make_unique<Subprocess>(argv, /*merge_stderr=*/true);
  if (p.on_host) {
    const std::string prefix = "vcan-vm host-sim: tty ";
    const auto line = p.sim->ReadLine(std::chrono::seconds(20));
    const size_t lag_at = line ? line->find(" lag ") : std::string::npos;
    if (!line || line->rfind(prefix, 0) != 0 || lag_at == std::string::npos) {
      *error = line ? *line : "host-sim: no output in 20 s";
      p.sim.reset();
      return p;
    }
    p.tty = line->substr(prefix.size(), lag_at - prefix.size());
    p.lag_file = line->substr(lag_at + 5);
  }
  const auto banner = p.sim->ReadLine(std::chrono::seconds(20));
  if (!banner || banner->find("lm629-sim: pty") == std::string::npos) {
    *error = banner ? *banner : "no output in 20 s";
    p.sim.reset();
    return p;
  }
  if (p.on_host) {
    // The broker's socat opens the pty (lm629-sim resets the board then, as on a DTR open):
    // only from then on does the guest's tty reach it, so a daemon started earlier would
    // send its first requests into nothing.
    for (;;) {
      const auto line = p.sim->ReadLine(std::chrono::seconds(20));
      if (!line) {
        *error = "lm629-sim on the host: its pty was not joined to " + p.tty + " within 20 s";
        p.sim.reset();
        break;
      }
      if (line->find("lm629-sim: host opened the pty") != std::string::npos)
        break;
    }
  }
  return p;
}

}  // namespace tvs::testsupport
