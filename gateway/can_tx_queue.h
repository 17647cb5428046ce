// Bounded transmit queue in front of a non-blocking CAN socket. When the kernel answers
// ENOBUFS/EAGAIN (the interface's tx queue or the socket buffer is full), frames wait here,
// in order, until the socket is writable again; only when this queue is full too is a frame
// refused, and the caller is told so. No frame is ever dropped silently.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>

#include "protocol/can_frame.h"

namespace tvs::gateway {

class CanTxQueue {
 public:
  /// What one write attempt did: written, try later (ENOBUFS/EAGAIN), or failed for good.
  enum class WriteOutcome { kWritten, kRetryLater, kFailed };
  using Writer = std::function<WriteOutcome(const protocol::CanFrame&)>;

  enum class SendOutcome {
    kSent,       // written to the kernel now
    kQueued,     // kept for FlushPending(); watch the fd for EPOLLOUT
    kQueueFull,  // refused: the queue holds `capacity` frames already (counted in refused())
    kFailed,     // the writer failed for good (interface gone, ...); the frame is not kept
  };

  explicit CanTxQueue(size_t capacity) : capacity_(capacity) {}

  /// Sends now if nothing is waiting, else appends so frames keep their order.
  SendOutcome Send(const protocol::CanFrame& frame, const Writer& write);

  /// Writes waiting frames until the writer asks to retry later or fails.
  /// @returns false if a write failed for good (the failing frame is dropped and counted
  /// in failed()), true otherwise.
  bool FlushPending(const Writer& write);

  bool empty() const { return pending_.empty(); }
  size_t size() const { return pending_.size(); }
  uint64_t refused() const { return refused_; }
  uint64_t failed() const { return failed_; }
  uint64_t deferred() const { return deferred_; }

 private:
  size_t capacity_;
  std::deque<protocol::CanFrame> pending_;
  uint64_t refused_ = 0;
  uint64_t failed_ = 0;
  uint64_t deferred_ = 0;
};

}  // namespace tvs::gateway
