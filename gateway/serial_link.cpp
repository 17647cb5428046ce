#include "gateway/serial_link.h"

#include <sys/epoll.h>

#include <array>
#include <utility>

#include "gateway/log.h"

namespace tvs::gateway {

namespace {

LinkClientConfig ClientConfig(const SerialLinkConfig& c) {
  LinkClientConfig client = c.client;
  client.baud = c.baud;
  client.boot_wait = c.reset_on_open ? c.boot_wait : LinkDuration{0};
  return client;
}

}  // namespace

SerialLink::SerialLink(EventLoop& loop, SerialLinkConfig config, Clock clock)
    : loop_(loop),
      config_(std::move(config)),
      clock_(clock ? std::move(clock) : Clock([] { return std::chrono::steady_clock::now(); })),
      client_(ClientConfig(config_)) {}

SerialLink::~SerialLink() {
  if (port_)
    loop_.Remove(port_->fd());
  if (config_.manage_loop_deadline) {
    loop_.SetDeadline(std::nullopt);
    loop_.OnDeadline(nullptr);  // it captured `this`
  }
}

void SerialLink::Start() {
  TryOpen(clock_());
  Rearm();
}

void SerialLink::TryOpen(LinkTimePoint now) {
  next_open_.reset();
  auto port = PosixSerialPort::Open(config_.path, config_.baud);
  if (!port.has_value()) {
    ++open_failures_;
    // Log each new reason once, not every 500 ms.
    if (port.error().err != last_open_errno_)
      Log(LogLevel::kWarning,
          "serial link: {} (retrying every {} ms)",
          port.error().Describe(),
          config_.reopen_interval.count() / 1000);
    last_open_errno_ = port.error().err;
    next_open_ = now + config_.reopen_interval;
    return;
  }
  port_ = std::move(port.value());
  // Stale bytes from before the open (a previous session, bootloader noise) are dropped; the
  // decoder would skip them anyway, but they would count as framing errors.
  (void)port_->Flush();
  auto added = loop_.Add(port_->fd(), EPOLLIN, [this](uint32_t events) { OnReadable(events); });
  if (!added.has_value()) {
    Log(LogLevel::kError, "serial link: {}", added.error().Describe());
    port_.reset();
    ++open_failures_;
    next_open_ = now + config_.reopen_interval;
    return;
  }
  watching_out_ = false;
  ++opens_;
  last_open_errno_ = 0;
  Log(LogLevel::kInfo, "serial link: opened {} at {} baud", config_.path, config_.baud);
  client_.OnTransportOpened(now);
  WriteOut();
}

void SerialLink::Close(const std::string& why) {
  if (!port_)
    return;
  Log(LogLevel::kWarning,
      "serial link: {}: closing, reopening every {} ms",
      why,
      config_.reopen_interval.count() / 1000);
  loop_.Remove(port_->fd());
  port_.reset();
  watching_out_ = false;
  ++hangups_;
  client_.OnTransportClosed();
  next_open_ = clock_() + config_.reopen_interval;
}

void SerialLink::OnReadable(uint32_t events) {
  if (!port_)
    return;
  if (events & EPOLLOUT)
    WriteOut();
  if (port_ && (events & (EPOLLIN | EPOLLHUP | EPOLLERR))) {
    std::array<uint8_t, 4096> buffer{};
    for (;;) {
      auto n = port_->Read(buffer);
      if (!n.has_value()) {
        Close(n.error().Describe());
        break;
      }
      if (*n == 0)
        break;
      client_.OnBytes(std::span<const uint8_t>(buffer.data(), *n), clock_());
      if (!port_)
        break;
    }
    // A hang-up with nothing left to read: pty master closed or USB device gone.
    if (port_ && (events & (EPOLLHUP | EPOLLERR)))
      Close("hang-up");
  }
  WriteOut();
  Rearm();
}

void SerialLink::Flush() {
  WriteOut();
  Rearm();
}

void SerialLink::WriteOut() {
  if (!port_)
    return;
  while (!client_.PendingOutput().empty()) {
    auto n = port_->Write(client_.PendingOutput());
    if (!n.has_value()) {
      Close(n.error().Describe());
      return;
    }
    if (*n == 0)
      break;  // kernel buffer full: wait for EPOLLOUT
    client_.ConsumeOutput(*n);
  }
  UpdateWatch();
}

void SerialLink::UpdateWatch() {
  if (!port_)
    return;
  const bool want_out = !client_.PendingOutput().empty();
  if (want_out == watching_out_)
    return;
  auto r = loop_.Modify(port_->fd(), want_out ? (EPOLLIN | EPOLLOUT) : EPOLLIN);
  if (!r.has_value()) {
    Close(r.error().Describe());
    return;
  }
  watching_out_ = want_out;
}

void SerialLink::Tick() {
  const LinkTimePoint now = clock_();
  if (!port_ && next_open_ && now >= *next_open_)
    TryOpen(now);
  const auto due = client_.NextDeadline();
  if (due && now >= *due)
    client_.Tick(now);
  WriteOut();
  Rearm();
}

std::optional<LinkTimePoint> SerialLink::NextDeadline() const {
  std::optional<LinkTimePoint> next = client_.NextDeadline();
  if (!port_ && next_open_ && (!next || *next_open_ < *next))
    next = next_open_;
  return next;
}

void SerialLink::Rearm() {
  if (!config_.manage_loop_deadline)
    return;
  loop_.OnDeadline([this] { Tick(); });
  loop_.SetDeadline(NextDeadline());
}

}  // namespace tvs::gateway
