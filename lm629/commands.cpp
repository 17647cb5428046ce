#include "lm629/commands.h"

#include <cstdlib>

namespace tvs::lm629 {

std::optional<CommandInfo> FindCommand(uint8_t code) {
  for (const CommandInfo& info : kCommandTable) {
    if (CommandCode(info.command) == code)
      return info;
  }
  return std::nullopt;
}

const CommandInfo& Info(Lm629Command command) {
  for (const CommandInfo& info : kCommandTable) {
    if (info.command == command)
      return info;
  }
  // Every enumerator is in kCommandTable (checked by commands_test); an out-of-range cast
  // is a programmer error.
  std::abort();
}

std::string_view Mnemonic(Lm629Command command) { return Info(command).mnemonic; }

}  // namespace tvs::lm629
