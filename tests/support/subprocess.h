// A child process for integration tests (candump, cansend, cangen, the daemon, lm629-sim):
// argv-based (no shell), stdout (and optionally stderr) read line by line with a deadline,
// killed on destruction. Test-only: the daemon itself never spawns programs.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace tvs::testsupport {

class Subprocess {
 public:
  /// Starts argv[0] (looked up in PATH) with stdout piped to us; stderr is merged into
  /// stdout when `merge_stderr`. Aborts the test program if fork/exec plumbing fails.
  explicit Subprocess(std::vector<std::string> argv, bool merge_stderr = false);
  ~Subprocess();
  Subprocess(const Subprocess&) = delete;
  Subprocess& operator=(const Subprocess&) = delete;

  /// Next line of output without its newline, or nullopt at `timeout` or end of output.
  std::optional<std::string> ReadLine(std::chrono::milliseconds timeout);
  /// Waits for the process to exit; returns its exit status (128+signal if killed), or
  /// nullopt if it is still running at `timeout`.
  std::optional<int> Wait(std::chrono::milliseconds timeout);
  /// Sends `sig` (SIGTERM by default).
  void Signal(int sig);
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  int out_fd_ = -1;
  std::string buffer_;
  bool eof_ = false;
  std::optional<int> status_;
};

/// Runs argv to completion (output discarded unless `output` is given); returns the exit
/// status, or -1 if it did not finish within `timeout` (then it is killed).
int RunCommand(std::vector<std::string> argv,
               std::chrono::milliseconds timeout = std::chrono::seconds(30),
               std::string* output = nullptr);

/// True when `program` is found in PATH.
bool HaveProgram(const std::string& program);

}  // namespace tvs::testsupport
