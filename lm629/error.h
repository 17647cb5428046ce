// Errors of the LM629 layer (docs/architecture.md: errors are values). The CiA 402 drive maps them
// to SDO aborts and EMCYs in one place (ToSdoAbort(Lm629Error), not here).
#pragma once

#include <cstdint>
#include <string_view>

namespace tvs::lm629 {

enum class Lm629Error : uint8_t {
  kBusyTimeout,      // the busy bit stayed set for the whole poll limit (datasheet: <= 100 us)
  kCommandError,     // status bit 1 was set after a command (e.g. STT refused during motion)
  kOutOfRange,       // a value the chip cannot represent (never wrapped silently)
  kResetFailed,      // the reset check never saw 84h/C4h then 80h/C0h
  kLinkError,        // the port could not carry the transaction (serial link down, CRC, ...)
  kNotInitialized,   // an operation needs a successful reset check first
  kInvalidArgument,  // a request that is well-formed but not allowed (e.g. PORT12 on LM629)
  kProtocolError,    // a reply that does not fit the request (wrong number of bytes)
};

/// A short human-readable message for `e`, for logs and CLI errors.
std::string_view Describe(Lm629Error e);

}  // namespace tvs::lm629
