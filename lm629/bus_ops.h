// The "batch" view of LM629 host-port traffic: an operation rendered as a flat list of bus
// transactions, so the serial link can ship a whole operation to the Arduino and have it
// executed atomically (no other host traffic between its cycles), and so the same list can
// be run locally over an Lm629Port (Lm629Driver::Execute). Fixed capacity, no heap: the
// firmware side can hold one without an allocator. Serialisation: docs/lm629.md "Batches".
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "lm629/commands.h"
#include "protocol/result.h"

namespace tvs::lm629 {

/// One step of a batch. The numeric values are part of the link contract: keep them.
enum class BusOpKind : uint8_t {
  kWaitNotBusy = 0,   // poll the status byte until bit 0 (busy) is 0; bounded, else
                      // kBusyTimeout. Precedes every command byte and every data word.
  kWriteCommand = 1,  // write `byte` to the command port (PS low)
  kWriteData = 2,     // write `byte` to the data port (PS high)
  kReadData = 3,      // read one data-port byte; appended to the reply
  kReadStatus = 4,    // read the status byte once (no wait); appended to the reply
  kWaitReset = 5,     // poll the status byte until (s & BFh) == 84h, the reset-complete
                      // value (LM629 datasheet p14); bounded, else kResetFailed
};

struct BusOp {
  BusOpKind kind = BusOpKind::kWaitNotBusy;
  uint8_t byte = 0;  // the byte written (kWriteCommand, kWriteData); 0 otherwise
  friend bool operator==(const BusOp&, const BusOp&) = default;
};

/// Largest batch any operation here builds is a full LTRJ + STT + status check (27 ops);
/// 64 leaves room for combined telemetry reads (RDSTAT+RDSIGS+RDRP+RDDP+RDRV = 27 ops).
inline constexpr size_t kMaxBatchOps = 64;
/// A reply holds one byte per kReadData/kReadStatus op, so it is never longer than this.
inline constexpr size_t kMaxReplyBytes = kMaxBatchOps;

/// A fixed-capacity list of bus ops. Appending past kMaxBatchOps is a programmer error
/// (GW_CHECK): every builder in this module stays within it by construction.
class BusBatch {
 public:
  void Push(BusOpKind kind, uint8_t byte = 0);

  /// Wait-not-busy, then the command byte (datasheet: busy check before every command).
  void AppendCommand(Lm629Command command);
  /// Wait-not-busy, then high byte, low byte (never a poll between the two bytes).
  void AppendWriteWord(uint16_t word);
  /// Two words, high word first.
  void AppendWriteLong(uint32_t value);
  /// Wait-not-busy, then two data reads (high byte, low byte).
  void AppendReadWord();
  /// Two AppendReadWord(), high word first.
  void AppendReadLong();
  /// Appends all ops of `other`.
  void Append(const BusBatch& other);

  std::span<const BusOp> ops() const { return {ops_.data(), size_}; }
  size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  /// Number of bytes the reply to this batch carries (kReadData + kReadStatus ops).
  size_t reply_size() const;

  friend bool operator==(const BusBatch& a, const BusBatch& b);

 private:
  std::array<BusOp, kMaxBatchOps> ops_{};
  size_t size_ = 0;
};

/// The bytes read by a batch, in op order.
class BusReply {
 public:
  void Push(uint8_t byte);
  std::span<const uint8_t> bytes() const { return {bytes_.data(), size_}; }
  size_t size() const { return size_; }

 private:
  std::array<uint8_t, kMaxReplyBytes> bytes_{};
  size_t size_ = 0;
};

}  // namespace tvs::lm629
