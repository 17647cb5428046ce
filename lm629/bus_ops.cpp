#include "lm629/bus_ops.h"

#include <algorithm>

namespace tvs::lm629 {

void BusBatch::Push(BusOpKind kind, uint8_t byte) {
  GW_CHECK(size_ < kMaxBatchOps);
  ops_[size_++] = BusOp{kind, byte};
}

void BusBatch::AppendCommand(Lm629Command command) {
  Push(BusOpKind::kWaitNotBusy);
  Push(BusOpKind::kWriteCommand, CommandCode(command));
}

void BusBatch::AppendWriteWord(uint16_t word) {
  const std::array<uint8_t, 2> bytes = WordToBytes(word);
  Push(BusOpKind::kWaitNotBusy);
  Push(BusOpKind::kWriteData, bytes[0]);
  Push(BusOpKind::kWriteData, bytes[1]);
}

void BusBatch::AppendWriteLong(uint32_t value) {
  const std::array<uint16_t, 2> words = LongToWords(value);
  AppendWriteWord(words[0]);
  AppendWriteWord(words[1]);
}

void BusBatch::AppendReadWord() {
  Push(BusOpKind::kWaitNotBusy);
  Push(BusOpKind::kReadData);
  Push(BusOpKind::kReadData);
}

void BusBatch::AppendReadLong() {
  AppendReadWord();
  AppendReadWord();
}

void BusBatch::Append(const BusBatch& other) {
  for (const BusOp& op : other.ops())
    Push(op.kind, op.byte);
}

size_t BusBatch::reply_size() const {
  return static_cast<size_t>(std::count_if(ops().begin(), ops().end(), [](const BusOp& op) {
    return op.kind == BusOpKind::kReadData || op.kind == BusOpKind::kReadStatus;
  }));
}

bool operator==(const BusBatch& a, const BusBatch& b) {
  return std::equal(a.ops().begin(), a.ops().end(), b.ops().begin(), b.ops().end());
}

void BusReply::Push(uint8_t byte) {
  GW_CHECK(size_ < kMaxReplyBytes);
  bytes_[size_++] = byte;
}

}  // namespace tvs::lm629
