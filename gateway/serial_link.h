// The I/O shell around LinkClient (docs/link-protocol.md "The daemon's link client"): opens the
// serial port (PosixSerialPort) at the configured baud, registers it with the EventLoop, feeds
// received bytes and the time to the client, writes the client's output (partial writes kept
// for EPOLLOUT), and survives the port going away: on EIO/hang-up it closes the port and tries
// to open it again every `reopen_interval` (USB replug, lm629-sim restart), and after every
// open the client waits for the device's boot hello again.
//
// Deadlines: the EventLoop has a single deadline timer, shared with the other cores in the
// daemon. SerialLink therefore exposes NextDeadline()/Tick() for the owner to combine; with
// `manage_loop_deadline` it arms the loop's deadline itself (tools and tests with no other
// timers).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "gateway/event_loop.h"
#include "gateway/link_client.h"
#include "gateway/posix_serial_port.h"

namespace tvs::gateway {

struct SerialLinkConfig {
  std::string path;  ///< e.g. /dev/ttyACM0, or the symlink lm629-sim --link made
  uint32_t baud = 1000000;
  /// Interval between open attempts while the port is missing or after a hang-up.
  LinkDuration reopen_interval{500000};
  /// Opening a real Mega's USB port raises DTR, which resets the board: its bootloader runs
  /// and then the firmware sends the boot hello. UNCERTAIN (the stk500v2 bootloader's delay
  /// on this board was not measured; Arduino tools wait about 1-2 s): with this set the client
  /// waits up to `boot_wait` for the boot hello before sending hello anyway.
  bool reset_on_open = true;
  LinkDuration boot_wait{2500000};
  /// Arm the EventLoop's deadline from NextDeadline() after every event (no other timers).
  bool manage_loop_deadline = false;
  /// Client settings; `baud` and `boot_wait` above override the client's.
  LinkClientConfig client;
};

class SerialLink {
 public:
  using Clock = std::function<LinkTimePoint()>;

  /// `loop` must outlive the link. `clock` defaults to std::chrono::steady_clock::now (the
  /// EventLoop's clock); tests pass a fake one and call Tick() themselves.
  SerialLink(EventLoop& loop, SerialLinkConfig config, Clock clock = nullptr);
  ~SerialLink();
  SerialLink(const SerialLink&) = delete;
  SerialLink& operator=(const SerialLink&) = delete;

  /// First open attempt. A failure is not fatal: it is logged and retried every
  /// `reopen_interval` from Tick().
  void Start();

  /// Runs the client's timers and a due reopen attempt, then writes pending output.
  void Tick();
  /// Earliest of the client's deadline and the next reopen attempt.
  std::optional<LinkTimePoint> NextDeadline() const;

  /// The protocol core (requests, telemetry, statistics). Call Flush() after submitting
  /// requests outside a SerialLink callback so the bytes go out at once.
  LinkClient& client() { return client_; }
  const LinkClient& client() const { return client_; }
  /// Writes as much of the client's output as the port takes now (the rest on EPOLLOUT) and
  /// re-arms the loop deadline when managed.
  void Flush();

  bool port_open() const { return port_ != nullptr; }
  uint64_t opens() const { return opens_; }
  uint64_t open_failures() const { return open_failures_; }
  uint64_t hangups() const { return hangups_; }

 private:
  void TryOpen(LinkTimePoint now);
  void Close(const std::string& why);
  void OnReadable(uint32_t events);
  void WriteOut();
  void UpdateWatch();
  void Rearm();

  EventLoop& loop_;
  SerialLinkConfig config_;
  Clock clock_;
  LinkClient client_;
  std::unique_ptr<PosixSerialPort> port_;
  bool watching_out_ = false;
  std::optional<LinkTimePoint> next_open_;
  uint64_t opens_ = 0;
  uint64_t open_failures_ = 0;
  uint64_t hangups_ = 0;
  int last_open_errno_ = 0;
};

}  // namespace tvs::gateway
