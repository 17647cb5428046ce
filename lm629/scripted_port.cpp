#include "lm629/scripted_port.h"

#include <gtest/gtest.h>

#include <cstdio>

namespace tvs::lm629 {

void PrintTo(Lm629Error e, std::ostream* os) { *os << Describe(e); }

namespace {

std::string Hex(uint8_t byte) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "%02Xh", byte);
  return buf;
}

bool IsWrite(TransactionKind kind) {
  return kind == TransactionKind::kWriteCommand || kind == TransactionKind::kWriteData;
}

}  // namespace

std::string ToString(const Lm629Transaction& t) {
  std::string s;
  switch (t.kind) {
    case TransactionKind::kWriteCommand: {
      s = "write command " + Hex(t.byte);
      const std::optional<CommandInfo> info = FindCommand(t.byte);
      s += info ? " (" + std::string(info->mnemonic) + ")" : " (undefined)";
      break;
    }
    case TransactionKind::kWriteData:
      s = "write data " + Hex(t.byte);
      break;
    case TransactionKind::kReadData:
      s = "read data -> " + Hex(t.byte);
      break;
    case TransactionKind::kReadStatus:
      s = "read status -> " + Hex(t.byte);
      break;
  }
  if (t.error)
    s += " failing with " + std::string(Describe(*t.error));
  return s;
}

ScriptedLm629Port::ScriptedLm629Port(std::vector<Lm629Transaction> script)
    : script_(std::move(script)) {}

ScriptedLm629Port::~ScriptedLm629Port() {
  if (!finalized_)
    ADD_FAILURE() << "ScriptedLm629Port destroyed without Finalize()";
}

void ScriptedLm629Port::Expect(std::initializer_list<Lm629Transaction> more) {
  script_.insert(script_.end(), more.begin(), more.end());
}

void ScriptedLm629Port::Expect(const std::vector<Lm629Transaction>& more) {
  script_.insert(script_.end(), more.begin(), more.end());
}

void ScriptedLm629Port::Finalize() {
  finalized_ = true;
  if (next_ >= script_.size())
    return;
  std::string left;
  for (size_t i = next_; i < script_.size(); ++i) {
    left += "\n  #" + std::to_string(i) + ": " + ToString(script_[i]);
  }
  ADD_FAILURE() << (script_.size() - next_) << " expected LM629 transaction(s) not used:" << left;
}

std::optional<Lm629Transaction> ScriptedLm629Port::Take(const Lm629Transaction& actual) {
  std::string what = ToString(actual);
  if (!IsWrite(actual.kind))
    what = what.substr(0, what.find(" ->"));
  if (next_ >= script_.size()) {
    ADD_FAILURE() << "unexpected LM629 transaction #" << next_ << ": " << what
                  << " (script exhausted)";
    return std::nullopt;
  }
  const Lm629Transaction& expected = script_[next_];
  if (expected.kind != actual.kind || (IsWrite(actual.kind) && expected.byte != actual.byte)) {
    ADD_FAILURE() << "LM629 transaction #" << next_ << ": got " << what << ", expected "
                  << ToString(expected);
    return std::nullopt;
  }
  ++next_;
  return expected;
}

Result<void, Lm629Error> ScriptedLm629Port::DoWriteCommand(uint8_t code) {
  const auto t = Take({TransactionKind::kWriteCommand, code, std::nullopt});
  if (!t)
    return Unexpected(Lm629Error::kLinkError);
  if (t->error)
    return Unexpected(*t->error);
  return {};
}

Result<void, Lm629Error> ScriptedLm629Port::DoWriteData(uint8_t byte) {
  const auto t = Take({TransactionKind::kWriteData, byte, std::nullopt});
  if (!t)
    return Unexpected(Lm629Error::kLinkError);
  if (t->error)
    return Unexpected(*t->error);
  return {};
}

Result<uint8_t, Lm629Error> ScriptedLm629Port::DoReadData() {
  const auto t = Take({TransactionKind::kReadData, 0, std::nullopt});
  if (!t)
    return Unexpected(Lm629Error::kLinkError);
  if (t->error)
    return Unexpected(*t->error);
  return t->byte;
}

Result<uint8_t, Lm629Error> ScriptedLm629Port::DoReadStatus() {
  const auto t = Take({TransactionKind::kReadStatus, 0, std::nullopt});
  if (!t)
    return Unexpected(Lm629Error::kLinkError);
  if (t->error)
    return Unexpected(*t->error);
  return t->byte;
}

}  // namespace tvs::lm629
