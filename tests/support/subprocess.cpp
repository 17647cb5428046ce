#include "tests/support/subprocess.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>

namespace tvs::testsupport {
namespace {

using Clock = std::chrono::steady_clock;

[[noreturn]] void Die(const char* what) {
  std::perror(what);
  std::abort();
}

int MillisLeft(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
  return left.count() < 0 ? 0 : static_cast<int>(left.count());
}

}  // namespace

Subprocess::Subprocess(std::vector<std::string> argv, bool merge_stderr) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0)
    Die("pipe2");
  pid_ = ::fork();
  if (pid_ < 0)
    Die("fork");
  if (pid_ == 0) {
    ::dup2(fds[1], STDOUT_FILENO);
    if (merge_stderr)
      ::dup2(fds[1], STDERR_FILENO);
    const int devnull = ::open("/dev/null", O_RDONLY);
    if (devnull >= 0)
      ::dup2(devnull, STDIN_FILENO);
    std::vector<char*> args;
    for (auto& a : argv)
      args.push_back(a.data());
    args.push_back(nullptr);
    ::execvp(args[0], args.data());
    std::fprintf(stderr, "exec %s failed\n", args[0]);
    ::_exit(127);
  }
  ::close(fds[1]);
  out_fd_ = fds[0];
}

Subprocess::~Subprocess() {
  if (!status_) {
    ::kill(pid_, SIGKILL);
    int st;
    ::waitpid(pid_, &st, 0);
  }
  if (out_fd_ >= 0)
    ::close(out_fd_);
}

std::optional<std::string> Subprocess::ReadLine(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    const size_t nl = buffer_.find('\n');
    if (nl != std::string::npos) {
      std::string line = buffer_.substr(0, nl);
      buffer_.erase(0, nl + 1);
      return line;
    }
    if (eof_) {
      if (buffer_.empty())
        return std::nullopt;
      std::string line;
      line.swap(buffer_);
      return line;
    }
    pollfd p{out_fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, MillisLeft(deadline));
    if (r == 0)
      return std::nullopt;
    if (r < 0)
      continue;
    char chunk[4096];
    const ssize_t n = ::read(out_fd_, chunk, sizeof chunk);
    if (n <= 0) {
      eof_ = true;
    } else {
      buffer_.append(chunk, static_cast<size_t>(n));
    }
  }
}

std::optional<int> Subprocess::Wait(std::chrono::milliseconds timeout) {
  if (status_)
    return status_;
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    int st = 0;
    const pid_t r = ::waitpid(pid_, &st, WNOHANG);
    if (r == pid_) {
      status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      return status_;
    }
    if (Clock::now() >= deadline)
      return std::nullopt;
    ::usleep(2000);
  }
}

void Subprocess::Signal(int sig) {
  if (!status_)
    ::kill(pid_, sig);
}

int RunCommand(std::vector<std::string> argv,
               std::chrono::milliseconds timeout,
               std::string* output) {
  Subprocess p(std::move(argv), /*merge_stderr=*/true);
  const auto deadline = Clock::now() + timeout;
  while (auto line = p.ReadLine(std::chrono::milliseconds(MillisLeft(deadline)))) {
    if (output)
      *output += *line + "\n";
  }
  auto st = p.Wait(std::chrono::milliseconds(MillisLeft(deadline)));
  return st ? *st : -1;
}

bool HaveProgram(const std::string& program) {
  return RunCommand({"sh", "-c", "command -v " + program}) == 0;
}

}  // namespace tvs::testsupport
