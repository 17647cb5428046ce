// ScriptedLm629Port: a test double that replays an expected list of host-port transactions
// (docs/architecture.md: hardware seams are small interfaces, after pigweed's pw_i2c
// MockInitiator). Any transaction that is not the next expected one fails the test with ADD_FAILURE
// naming both, and returns kLinkError so the code under test stops. Finalize() fails the test if
// expected transactions are left. Part of the gw_lm629_testing library (links GoogleTest); never
// used in production code.
#pragma once

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "lm629/error.h"
#include "lm629/port.h"

namespace tvs::lm629 {

/// gtest printer, so failures show "kBusyTimeout"-style text instead of numbers.
void PrintTo(Lm629Error e, std::ostream* os);

enum class TransactionKind : uint8_t { kWriteCommand, kWriteData, kReadData, kReadStatus };

/// One expected bus cycle: for writes `byte` is the expected byte, for reads the reply.
/// If `error` is set the port returns it instead (for writes, after the byte matched).
struct Lm629Transaction {
  TransactionKind kind = TransactionKind::kReadStatus;
  uint8_t byte = 0;
  std::optional<Lm629Error> error;
};

/// Readable form, e.g. "write command 1Eh (LFIL)", "read status -> 80h".
std::string ToString(const Lm629Transaction& t);

// Script builders.
inline Lm629Transaction ExpectCommand(uint8_t code) {
  return {TransactionKind::kWriteCommand, code, std::nullopt};
}
inline Lm629Transaction ExpectCommand(Lm629Command command) {
  return ExpectCommand(CommandCode(command));
}
inline Lm629Transaction ExpectData(uint8_t byte) {
  return {TransactionKind::kWriteData, byte, std::nullopt};
}
inline Lm629Transaction ReadDataReturns(uint8_t byte) {
  return {TransactionKind::kReadData, byte, std::nullopt};
}
inline Lm629Transaction ReadStatusReturns(uint8_t status) {
  return {TransactionKind::kReadStatus, status, std::nullopt};
}
inline Lm629Transaction Failing(TransactionKind kind, Lm629Error error, uint8_t byte = 0) {
  return {kind, byte, error};
}

class ScriptedLm629Port final : public Lm629Port {
 public:
  ScriptedLm629Port() = default;
  explicit ScriptedLm629Port(std::vector<Lm629Transaction> script);
  /// Fails the test if Finalize() was never called (a forgotten check is a silent pass).
  ~ScriptedLm629Port() override;

  /// Appends more expected transactions.
  void Expect(std::initializer_list<Lm629Transaction> more);
  void Expect(const std::vector<Lm629Transaction>& more);
  /// ADD_FAILURE listing every expected transaction that was not used.
  void Finalize();
  /// Transactions consumed so far.
  size_t consumed() const { return next_; }

 private:
  Result<void, Lm629Error> DoWriteCommand(uint8_t code) override;
  Result<void, Lm629Error> DoWriteData(uint8_t byte) override;
  Result<uint8_t, Lm629Error> DoReadData() override;
  Result<uint8_t, Lm629Error> DoReadStatus() override;
  /// Checks the next expected transaction against `actual`; returns it on a match.
  std::optional<Lm629Transaction> Take(const Lm629Transaction& actual);

  std::vector<Lm629Transaction> script_;
  size_t next_ = 0;
  bool finalized_ = false;
};

}  // namespace tvs::lm629
