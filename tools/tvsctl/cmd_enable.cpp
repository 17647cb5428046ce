// tvsctl enable NODE: the power state machine to Operation enabled (docs/tvsctl.md "enable").
#include <memory>

#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {
namespace {

class EnableCommand : public ProcedureCommand {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand("enable", "Drive the power state machine to Operation enabled");
    AddNode(c);
    return c;
  }

 private:
  std::unique_ptr<Procedure> Make(Tool& tool) override {
    return std::make_unique<EnableProcedure>(Cia402State::kOperationEnabled, tool.wait());
  }
};

}  // namespace

std::unique_ptr<Command> MakeEnableCommand() { return std::make_unique<EnableCommand>(); }

}  // namespace tvs::tvsctl
