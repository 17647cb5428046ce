#include "gateway/event_loop.h"

#include <signal.h>
#include <sys/epoll.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

namespace tvs::gateway {

EventLoop::EventLoop(int epoll_fd, int timer_fd) : epoll_fd_(epoll_fd), timer_fd_(timer_fd) {}

EventLoop::~EventLoop() {
  if (signal_fd_ >= 0)
    ::close(signal_fd_);
  if (timer_fd_ >= 0)
    ::close(timer_fd_);
  if (epoll_fd_ >= 0)
    ::close(epoll_fd_);
}

Result<std::unique_ptr<EventLoop>, SysError> EventLoop::Create() {
  const int ep = ::epoll_create1(EPOLL_CLOEXEC);
  if (ep < 0)
    return Unexpected(LastSysError("epoll_create1"));
  const int tfd = ::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
  if (tfd < 0) {
    SysError e = LastSysError("timerfd_create");
    ::close(ep);
    return Unexpected(e);
  }
  std::unique_ptr<EventLoop> loop(new EventLoop(ep, tfd));
  GW_TRY(loop->Add(tfd, EPOLLIN, [l = loop.get()](uint32_t) {
    uint64_t expirations;
    if (::read(l->timer_fd_, &expirations, sizeof expirations) < 0)
      return;  // spurious
    l->deadline_fired_ = true;
    if (l->on_deadline_)
      l->on_deadline_();
  }));
  return loop;
}

Result<void, SysError> EventLoop::Add(int fd, uint32_t events, FdHandler handler) {
  epoll_event ev{};
  ev.events = events;
  ev.data.fd = fd;
  if (::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, fd, &ev) < 0) {
    return Unexpected(LastSysError("epoll_ctl ADD"));
  }
  handlers_[fd] = std::make_shared<FdHandler>(std::move(handler));
  return {};
}

Result<void, SysError> EventLoop::Modify(int fd, uint32_t events) {
  epoll_event ev{};
  ev.events = events;
  ev.data.fd = fd;
  if (::epoll_ctl(epoll_fd_, EPOLL_CTL_MOD, fd, &ev) < 0) {
    return Unexpected(LastSysError("epoll_ctl MOD"));
  }
  return {};
}

void EventLoop::Remove(int fd) {
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, fd, nullptr);
  handlers_.erase(fd);
}

void EventLoop::SetDeadline(std::optional<TimePoint> when) {
  // Re-arming an unchanged deadline is a wasted syscall on every wake-up.
  if (when == armed_ && !deadline_fired_)
    return;
  armed_ = when;
  deadline_fired_ = false;
  itimerspec spec{};
  if (when) {
    const auto ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(when->time_since_epoch()).count();
    // An absolute time of 0 would disarm the timer; clamp to 1 ns so "now or earlier" fires.
    const long long t = ns > 0 ? ns : 1;
    spec.it_value.tv_sec = static_cast<time_t>(t / 1000000000);
    spec.it_value.tv_nsec = static_cast<long>(t % 1000000000);
  }
  ::timerfd_settime(timer_fd_, TFD_TIMER_ABSTIME, &spec, nullptr);
}

Result<void, SysError> EventLoop::HandleSignals(std::initializer_list<int> signals,
                                                std::function<void(int)> handler) {
  sigset_t mask;
  sigemptyset(&mask);
  for (int s : signals)
    sigaddset(&mask, s);
  if (::sigprocmask(SIG_BLOCK, &mask, nullptr) < 0)
    return Unexpected(LastSysError("sigprocmask"));
  signal_fd_ = ::signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
  if (signal_fd_ < 0)
    return Unexpected(LastSysError("signalfd"));
  on_signal_ = std::move(handler);
  return Add(signal_fd_, EPOLLIN, [this](uint32_t) {
    signalfd_siginfo info;
    while (::read(signal_fd_, &info, sizeof info) == static_cast<ssize_t>(sizeof info)) {
      if (on_signal_)
        on_signal_(static_cast<int>(info.ssi_signo));
    }
  });
}

Result<void, SysError> EventLoop::Dispatch(int timeout_ms) {
  epoll_event events[16];
  const int n = ::epoll_wait(epoll_fd_, events, 16, timeout_ms);
  ++wakeups_;
  if (n < 0) {
    if (errno == EINTR)
      return {};
    return Unexpected(LastSysError("epoll_wait"));
  }
  for (int i = 0; i < n; ++i) {
    // Hold the handler alive even if it removes itself.
    auto it = handlers_.find(events[i].data.fd);
    if (it == handlers_.end())
      continue;
    std::shared_ptr<FdHandler> h = it->second;
    (*h)(events[i].events);
  }
  return {};
}

Result<void, SysError> EventLoop::Run() {
  stopped_ = false;
  while (!stopped_)
    GW_TRY(Dispatch(-1));
  return {};
}

Result<void, SysError> EventLoop::RunOnce(std::chrono::milliseconds timeout) {
  return Dispatch(static_cast<int>(timeout.count()));
}

}  // namespace tvs::gateway
