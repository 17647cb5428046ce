#include "gateway/can_tx_queue.h"

namespace tvs::gateway {

CanTxQueue::SendOutcome CanTxQueue::Send(const protocol::CanFrame& frame, const Writer& write) {
  if (pending_.empty()) {
    switch (write(frame)) {
      case WriteOutcome::kWritten:
        return SendOutcome::kSent;
      case WriteOutcome::kFailed:
        ++failed_;
        return SendOutcome::kFailed;
      case WriteOutcome::kRetryLater:
        break;
    }
  }
  if (pending_.size() >= capacity_) {
    ++refused_;
    return SendOutcome::kQueueFull;
  }
  pending_.push_back(frame);
  ++deferred_;
  return SendOutcome::kQueued;
}

bool CanTxQueue::FlushPending(const Writer& write) {
  while (!pending_.empty()) {
    switch (write(pending_.front())) {
      case WriteOutcome::kWritten:
        pending_.pop_front();
        break;
      case WriteOutcome::kRetryLater:
        return true;
      case WriteOutcome::kFailed:
        pending_.pop_front();
        ++failed_;
        return false;
    }
  }
  return true;
}

}  // namespace tvs::gateway
