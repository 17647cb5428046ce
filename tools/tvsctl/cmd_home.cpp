// tvsctl home NODE [--method M]: homing mode, waits for homing attained (docs/tvsctl.md
// "home").
#include <memory>

#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {
namespace {

class HomeCommand : public ProcedureCommand {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand("home", "Homing mode; waits for homing attained");
    AddNode(c);
    c->add_option("--method", method_, "homing method 0x6098 (35 = actual position; EPOS4: 37)")
        ->check(CLI::Range(-128, 127));
    return c;
  }

 private:
  std::unique_ptr<Procedure> Make(Tool& tool) override {
    return std::make_unique<HomeProcedure>(static_cast<int8_t>(method_), tool.wait());
  }

  int method_ = 35;
};

}  // namespace

std::unique_ptr<Command> MakeHomeCommand() { return std::make_unique<HomeCommand>(); }

}  // namespace tvs::tvsctl
