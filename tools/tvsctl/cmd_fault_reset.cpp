// tvsctl fault-reset NODE: controlword 0x0000 then 0x0080, the rising edge of bit 7
// (docs/tvsctl.md "enable").
#include <memory>

#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {
namespace {

class FaultResetCommand : public ProcedureCommand {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand("fault-reset", "Controlword 0x0000 then 0x0080");
    AddNode(c);
    return c;
  }

 private:
  std::unique_ptr<Procedure> Make(Tool& tool) override {
    return std::make_unique<FaultResetProcedure>(tool.wait());
  }
};

}  // namespace

std::unique_ptr<Command> MakeFaultResetCommand() { return std::make_unique<FaultResetCommand>(); }

}  // namespace tvs::tvsctl
