// tvsctl move NODE POS: a profile position move that waits for target reached (docs/tvsctl.md
// "move").
#include <memory>
#include <optional>

#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {
namespace {

class MoveCommand : public ProcedureCommand {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand("move", "Profile position move; waits for target reached");
    AddNode(c);
    c->add_option("POS", position_, "target position in increments")->required();
    c->add_flag("--relative", relative_, "POS is relative to the current target");
    c->add_option("--velocity", velocity_, "profile velocity 0x6081 in rpm");
    c->add_option("--accel", accel_, "profile acceleration/deceleration 0x6083/0x6084 in rpm/s");
    return c;
  }

 private:
  std::unique_ptr<Procedure> Make(Tool& tool) override {
    return std::make_unique<MoveProcedure>(MoveParams{.target = position_,
                                                      .relative = relative_,
                                                      .velocity_rpm = velocity_,
                                                      .acceleration_rpm_s = accel_,
                                                      .timeout = tool.wait()});
  }

  int32_t position_ = 0;
  bool relative_ = false;
  std::optional<uint32_t> velocity_;
  std::optional<uint32_t> accel_;
};

}  // namespace

std::unique_ptr<Command> MakeMoveCommand() { return std::make_unique<MoveCommand>(); }

}  // namespace tvs::tvsctl
