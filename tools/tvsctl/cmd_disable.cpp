// tvsctl disable NODE: the power state machine to Switch on disabled (docs/tvsctl.md "enable").
#include <memory>

#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {
namespace {

class DisableCommand : public ProcedureCommand {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand("disable", "Drive the power state machine to Switch on disabled");
    AddNode(c);
    return c;
  }

 private:
  std::unique_ptr<Procedure> Make(Tool& tool) override {
    return std::make_unique<EnableProcedure>(Cia402State::kSwitchOnDisabled, tool.wait());
  }
};

}  // namespace

std::unique_ptr<Command> MakeDisableCommand() { return std::make_unique<DisableCommand>(); }

}  // namespace tvs::tvsctl
