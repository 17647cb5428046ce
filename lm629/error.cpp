#include "lm629/error.h"

namespace tvs::lm629 {

std::string_view Describe(Lm629Error e) {
  switch (e) {
    case Lm629Error::kBusyTimeout:
      return "LM629 busy bit did not clear within the poll limit";
    case Lm629Error::kCommandError:
      return "LM629 reported a command error";
    case Lm629Error::kOutOfRange:
      return "value out of the LM629's range";
    case Lm629Error::kResetFailed:
      return "LM629 reset check failed";
    case Lm629Error::kLinkError:
      return "link to the LM629 failed";
    case Lm629Error::kNotInitialized:
      return "LM629 not initialized (no successful reset check)";
    case Lm629Error::kInvalidArgument:
      return "request not allowed for the LM629";
    case Lm629Error::kProtocolError:
      return "LM629 reply does not match the request";
  }
  return "unknown LM629 error";
}

}  // namespace tvs::lm629
