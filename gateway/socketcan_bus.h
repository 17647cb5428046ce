// SocketCAN raw socket for the epoll loop: the only place that converts between
// protocol::CanFrame and the kernel's struct can_frame.
#pragma once

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <variant>

#include "gateway/can_tx_queue.h"
#include "gateway/sys_error.h"
#include "protocol/can_frame.h"
#include "protocol/result.h"

namespace tvs::gateway {

/// One kernel acceptance filter: a received frame passes if (id & mask) == (filter.id & mask)
/// and its frame format (standard/extended) equals `extended` (CAN_EFF_FLAG is in the mask).
struct CanFilter {
  uint32_t id = 0;
  uint32_t mask = 0;
  bool extended = false;
};

/// A data or remote frame from the bus.
struct ReceivedFrame {
  protocol::CanFrame frame;
  std::chrono::nanoseconds timestamp{0};  // kernel receive time (SO_TIMESTAMPNS, CLOCK_REALTIME)
};

/// A CAN error frame (CAN_ERR_FLAG) as the driver reported it; see <linux/can/error.h>.
struct CanErrorReport {
  uint32_t error_class = 0;  // CAN_ERR_* class bits (CAN_ERR_BUSOFF, CAN_ERR_CRTL, ...)
  std::array<uint8_t, 8> data{};
  std::chrono::nanoseconds timestamp{0};
  bool bus_off() const;
  bool restarted() const;
  /// "bus-off", "controller problem (rx overflow)", ... for logs.
  std::string Describe() const;
};

using CanRxEvent = std::variant<ReceivedFrame, CanErrorReport>;

/// The acceptance filters in force on a socket as the daemon keeps them: one exact-match
/// standard-ID filter per CAN-ID. Update() hands a new set to `apply` (SocketCanBus::SetFilters
/// in the daemon, a fake in tests) only when it differs from the set in force, so the refresh
/// after every receive batch costs neither a setsockopt nor a heap allocation while nothing
/// changed. If `apply` fails the old set stays recorded (the next Update tries again).
class ReceiveFilterSet {
 public:
  static constexpr size_t kMaxIds = 64;

  /// `ids`: sorted, without duplicates, at most kMaxIds (GW_CHECK). True if `apply` ran.
  template <typename Apply>
  Result<bool, SysError> Update(std::span<const uint32_t> ids, Apply&& apply) {
    GW_CHECK(ids.size() <= kMaxIds);
    if (known_ && std::equal(ids.begin(), ids.end(), ids_.begin(), ids_.begin() + count_))
      return false;
    std::array<CanFilter, kMaxIds> filters;
    for (size_t i = 0; i < ids.size(); ++i)
      filters[i] = CanFilter{ids[i], 0x7FF, false};
    GW_TRY(apply(std::span<const CanFilter>(filters.data(), ids.size())));
    std::copy(ids.begin(), ids.end(), ids_.begin());
    count_ = ids.size();
    known_ = true;
    return true;
  }
  /// A new socket: nothing is known to be in force, the next Update applies.
  void Forget() { known_ = false; }
  std::span<const uint32_t> ids() const { return {ids_.data(), count_}; }

 private:
  std::array<uint32_t, kMaxIds> ids_{};
  size_t count_ = 0;
  bool known_ = false;
};

class SocketCanBus {
 public:
  struct Options {
    size_t tx_queue_frames = 1024;  // frames kept while the kernel answers ENOBUFS
    int rcvbuf_bytes = 0;        // SO_RCVBUFFORCE if permitted, else SO_RCVBUF; 0 = kernel default
    bool receive_errors = true;  // subscribe to all error frame classes
  };

  /// Opens a raw CAN socket bound to `ifname`, non-blocking, with receive timestamps, the
  /// kernel drop counter (SO_RXQ_OVFL) and error frames enabled.
  /// @returns ENODEV when the interface does not exist, ENETDOWN when it exists but is
  /// down, or the failing call's errno otherwise.
  static Result<std::unique_ptr<SocketCanBus>, SysError> Open(const std::string& ifname,
                                                              const Options& options);
  static Result<std::unique_ptr<SocketCanBus>, SysError> Open(const std::string& ifname) {
    return Open(ifname, Options{});
  }
  ~SocketCanBus();
  SocketCanBus(const SocketCanBus&) = delete;
  SocketCanBus& operator=(const SocketCanBus&) = delete;

  /// Replaces the kernel acceptance filters; an empty list receives nothing but errors.
  Result<void, SysError> SetFilters(std::span<const CanFilter> filters);
  /// Receives every frame again (the default after Open).
  Result<void, SysError> AcceptAll();

  /// Sends `frame` now, or queues it when the kernel answers ENOBUFS/EAGAIN; see CanTxQueue.
  /// kFailed means the interface went away or down (check last_tx_error()).
  CanTxQueue::SendOutcome Send(const protocol::CanFrame& frame);
  /// True while frames wait: the caller should watch fd() for EPOLLOUT and call FlushTx().
  bool tx_pending() const { return !tx_queue_.empty(); }
  /// Writes queued frames; false if a write failed for good (see last_tx_error()).
  bool FlushTx();
  const CanTxQueue& tx_queue() const { return tx_queue_; }
  const std::optional<SysError>& last_tx_error() const { return last_tx_error_; }

  /// Reads one frame without blocking. std::nullopt when nothing is waiting.
  /// @returns ENETDOWN when the interface went down; other errnos as the kernel gives them.
  Result<std::optional<CanRxEvent>, SysError> Receive();
  /// Reads up to min(out.size(), kMaxBatch) events without blocking in one recvmmsg call
  /// and returns how many it stored (0: nothing was waiting). Fewer than asked means the
  /// queue was empty at that moment: the daemon's loop then goes back to epoll without the
  /// extra read that Receive() needs to find out (one syscall per frame saved). Errors as
  /// Receive(); events read before an error are returned first, the error on the next call.
  static constexpr size_t kMaxBatch = 32;
  Result<size_t, SysError> ReceiveBatch(std::span<CanRxEvent> out);
  /// Blocks (poll on fd()) until the next data frame or `deadline`; error reports are
  /// skipped. For tools and tests with no event loop; the daemon uses Receive() on EPOLLIN.
  /// std::nullopt at the deadline; errors as Receive().
  Result<std::optional<ReceivedFrame>, SysError> ReceiveFrameUntil(
      std::chrono::steady_clock::time_point deadline);

  /// Frames the kernel dropped for this socket because its receive queue was full,
  /// as last reported by SO_RXQ_OVFL (a running total since Open).
  uint32_t kernel_dropped() const { return kernel_dropped_; }

  int fd() const { return fd_; }
  const std::string& ifname() const { return ifname_; }

 private:
  SocketCanBus(int fd, std::string ifname, size_t tx_queue_frames);
  CanTxQueue::WriteOutcome WriteOne(const protocol::CanFrame& frame);

  int fd_ = -1;
  std::string ifname_;
  CanTxQueue tx_queue_;
  std::optional<SysError> last_tx_error_;
  uint32_t kernel_dropped_ = 0;
};

}  // namespace tvs::gateway
