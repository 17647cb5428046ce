// tvsctl: CiA 402 master CLI (docs/tvsctl.md). main() only parses and dispatches: the global
// options and the parser are in command.h, each subcommand in its own cmd_<name>.cpp, and the
// bus side (a synchronous runner over SocketCanBus) in runner.h. The command line is parsed
// with CLI11, the only place exceptions are used; they are caught here.
//
// Exit codes: 0 ok, 1 environment error (CAN interface, file), 2 bad usage, 3 a node did not
// answer, 4 SDO abort, 5 the drive did not do what was asked (state, target, homing),
// 130 interrupted.
#include <exception>
#include <iostream>
#include <variant>

#include "tools/tvsctl/command.h"
#include "tools/tvsctl/runner.h"

int main(int argc, char** argv) {
  using namespace tvs::tvsctl;
  try {
    CommandLine command_line(AllCommands());
    const auto parsed = command_line.Parse(argc, argv, std::cout, std::cerr);
    if (const int* code = std::get_if<int>(&parsed)) {
      return *code;
    }
    InstallInterruptHandler();
    Tool tool(command_line.options());
    const auto r = std::get<Command*>(parsed)->Run(tool);
    if (!r.has_value() && Interrupted()) {  // monitor ends on Ctrl-C with exit 0
      std::cerr << "tvsctl: interrupted\n";
      return 130;
    }
    if (!r.has_value()) {
      std::cerr << "tvsctl: " << r.error().message << "\n";
      return r.error().code;
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "tvsctl: " << e.what() << "\n";
    return 1;
  }
}
