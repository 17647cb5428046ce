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
  ::unlink(tty.c_str());
  ::rmdir(dir.c_str());
}

Lm629SimPty StartLm629Sim(const std::string& bin_dir,
                          const std::string& name,
                          const std::vector<std::string>& extra,
                          std::string* error) {
  Lm629SimPty p;
  p.dir = bin_dir + "/../" + name + "." + std::to_string(::getpid());
  ::mkdir(p.dir.c_str(), 0700);
  p.tty = p.dir + "/tty";
  std::vector<std::string> argv = {bin_dir + "/lm629-sim", "--link", p.tty};
  argv.insert(argv.end(), extra.begin(), extra.end());
  p.sim = std::make_unique<Subprocess>(argv, /*merge_stderr=*/true);
  const auto banner = p.sim->ReadLine(std::chrono::seconds(20));
  if (!banner || banner->find("lm629-sim: pty") == std::string::npos) {
    *error = banner ? *banner : "no output in 20 s";
    p.sim.reset();
  }
  return p;
}

}  // namespace tvs::testsupport
