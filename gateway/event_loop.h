// The daemon's single epoll loop (CANopenLinux's CO_epoll_interface is the model): file
// descriptors with handlers, one deadline timer (timerfd on CLOCK_MONOTONIC, the clock of
// std::chrono::steady_clock, so cores' NextDeadline() values can be armed as they are), and
// signals delivered through signalfd. Nothing polls: the loop sleeps in epoll_wait until a
// descriptor is ready or the deadline is due.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <map>
#include <memory>
#include <optional>

#include "gateway/sys_error.h"
#include "protocol/result.h"

namespace tvs::gateway {

class EventLoop {
 public:
  using TimePoint = std::chrono::steady_clock::time_point;
  using FdHandler = std::function<void(uint32_t epoll_events)>;

  /// Creates the epoll instance and the deadline timerfd.
  static Result<std::unique_ptr<EventLoop>, SysError> Create();
  ~EventLoop();
  EventLoop(const EventLoop&) = delete;
  EventLoop& operator=(const EventLoop&) = delete;

  /// Watches `fd` for `events` (EPOLLIN, EPOLLOUT, ...); `handler` runs with what happened.
  /// The loop does not own `fd`.
  Result<void, SysError> Add(int fd, uint32_t events, FdHandler handler);
  /// Changes the events watched on `fd` (e.g. add EPOLLOUT while a tx queue is not empty).
  Result<void, SysError> Modify(int fd, uint32_t events);
  /// Stops watching `fd`; safe to call from inside its own handler.
  void Remove(int fd);

  /// Arms the single deadline: `on_deadline` runs once the steady clock reaches `when`
  /// (immediately if `when` is in the past). std::nullopt disarms it.
  void SetDeadline(std::optional<TimePoint> when);
  void OnDeadline(std::function<void()> handler) { on_deadline_ = std::move(handler); }

  /// Blocks `signals` for the process and delivers them to `handler` from the loop.
  Result<void, SysError> HandleSignals(std::initializer_list<int> signals,
                                       std::function<void(int signo)> handler);

  /// Runs until Stop(); returns an error only if epoll_wait itself fails.
  Result<void, SysError> Run();
  /// Runs one wait of at most `timeout` and the handlers it wakes (for tests and tools).
  Result<void, SysError> RunOnce(std::chrono::milliseconds timeout);
  void Stop() { stopped_ = true; }

  /// How many times epoll_wait returned: an idle daemon must not climb (no busy polling).
  uint64_t wakeups() const { return wakeups_; }

 private:
  EventLoop(int epoll_fd, int timer_fd);
  Result<void, SysError> Dispatch(int timeout_ms);

  int epoll_fd_ = -1;
  int timer_fd_ = -1;
  int signal_fd_ = -1;
  bool stopped_ = false;
  uint64_t wakeups_ = 0;
  std::map<int, std::shared_ptr<FdHandler>> handlers_;
  std::function<void()> on_deadline_;
  std::optional<TimePoint> armed_;  // what the timerfd holds now
  bool deadline_fired_ = false;     // the armed deadline expired (timerfd is disarmed)
  std::function<void(int)> on_signal_;
};

}  // namespace tvs::gateway
