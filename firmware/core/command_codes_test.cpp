// The firmware's own LM629 command codes (lm629_bus.h, C++14 for avr-g++) must equal the
// project's one command table in lm629/commands.h (C++20, host only).
#include <gtest/gtest.h>

#include "firmware/core/lm629_bus.h"
#include "lm629/commands.h"

namespace tvs::firmware {
namespace {

template <typename A, typename B>
bool Same(A a, B b) {
  return static_cast<uint8_t>(a) == static_cast<uint8_t>(b);
}

TEST(FirmwareCommandCodes, TelemetryReads_MatchLm629CommandTable) {
  EXPECT_TRUE(Same(Lm629Command::kReadRealPosition, lm629::Lm629Command::kReadRealPosition));
  EXPECT_TRUE(Same(Lm629Command::kReadDesiredPosition, lm629::Lm629Command::kReadDesiredPosition));
  EXPECT_TRUE(Same(Lm629Command::kReadRealVelocity, lm629::Lm629Command::kReadRealVelocity));
  EXPECT_TRUE(Same(Lm629Command::kReadSignals, lm629::Lm629Command::kReadSignals));
}

}  // namespace
}  // namespace tvs::firmware
