// tvsctl jog NODE RPM: profile velocity at RPM, 0 stops (docs/tvsctl.md "jog").
#include <memory>

#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {
namespace {

class JogCommand : public ProcedureCommand {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand("jog", "Profile velocity: run at RPM (0 stops)");
    AddNode(c);
    c->add_option("RPM", rpm_, "target velocity 0x60FF in rpm")->required();
    return c;
  }

 private:
  std::unique_ptr<Procedure> Make(Tool& tool) override {
    return std::make_unique<JogProcedure>(rpm_, tool.wait());
  }

  int32_t rpm_ = 0;
};

}  // namespace

std::unique_ptr<Command> MakeJogCommand() { return std::make_unique<JogCommand>(); }

}  // namespace tvs::tvsctl
