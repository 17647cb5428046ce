// The LM629 host port seam (docs/architecture.md: hardware seams are small interfaces): one
// byte-level bus cycle per call. The busy protocol is NOT done here: the driver (lm629/driver.h)
// polls ReadStatus() itself, so a port is a plain bus adapter. Implementations: SerialLm629Port
// (gateway/, over the link to the Arduino), sim::Lm629Chip (sim/), ScriptedLm629Port (tests).
#pragma once

#include <cstdint>

#include "lm629/commands.h"
#include "lm629/error.h"
#include "protocol/result.h"

namespace tvs::lm629 {

class Lm629Port {
 public:
  virtual ~Lm629Port() = default;

  /// Writes a command byte (PS low, WR strobe). Any byte is passed on, also codes the
  /// datasheet does not define, so a chip model can be tested with them.
  /// @returns kLinkError if the bus cycle could not be performed.
  Result<void, Lm629Error> WriteCommand(uint8_t code) { return DoWriteCommand(code); }
  Result<void, Lm629Error> WriteCommand(Lm629Command command) {
    return DoWriteCommand(CommandCode(command));
  }
  /// Writes one data byte (PS high, WR strobe). @returns kLinkError as above.
  Result<void, Lm629Error> WriteData(uint8_t byte) { return DoWriteData(byte); }
  /// Reads one data byte (PS high, RD strobe). @returns the byte, or kLinkError.
  Result<uint8_t, Lm629Error> ReadData() { return DoReadData(); }
  /// Reads the status byte (RDSTAT: PS low, RD strobe; allowed even while busy).
  /// @returns the raw byte (decode with StatusByte::Decode), or kLinkError.
  Result<uint8_t, Lm629Error> ReadStatus() { return DoReadStatus(); }

 private:
  virtual Result<void, Lm629Error> DoWriteCommand(uint8_t code) = 0;
  virtual Result<void, Lm629Error> DoWriteData(uint8_t byte) = 0;
  virtual Result<uint8_t, Lm629Error> DoReadData() = 0;
  virtual Result<uint8_t, Lm629Error> DoReadStatus() = 0;
};

}  // namespace tvs::lm629
