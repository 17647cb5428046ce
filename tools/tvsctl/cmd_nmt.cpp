// tvsctl nmt start|stop|preop|reset|reset-comm NODE|all (docs/tvsctl.md "nmt").
#include <iostream>
#include <map>
#include <memory>
#include <string>

#include "protocol/canopen/nmt.h"
#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {
namespace {

namespace canopen = protocol::canopen;
using protocol::CanFrame;
using std::chrono::milliseconds;

class NmtCommand : public Command {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand("nmt", "Send an NMT command");
    c->add_option("COMMAND", command_, "start | stop | preop | reset | reset-comm")
        ->required()
        ->check(CLI::IsMember({"start", "stop", "preop", "reset", "reset-comm"}));
    c->add_option("NODE", node_, "node id 1..127 or 'all'")->required();
    return c;
  }

  Result<void, Exit> Run(Tool& tool) override {
    static const std::map<std::string, canopen::NmtCommand> kCommands = {
        {"start", canopen::NmtCommand::kStart},
        {"stop", canopen::NmtCommand::kStop},
        {"preop", canopen::NmtCommand::kEnterPreOperational},
        {"reset", canopen::NmtCommand::kResetNode},
        {"reset-comm", canopen::NmtCommand::kResetCommunication}};
    GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_, true));
    GW_TRY_ASSIGN(auto link, tool.OpenLink());
    const CanFrame frame = canopen::EncodeNmtCommand(kCommands.at(command_), node);
    link->Send(frame);
    // Let the socket drain before the process exits.
    link->Pump(Clock::now() + milliseconds(20), [] { return false; }, {});
    if (tool.json()) {
      std::cout << "{\"nmt\":" << Json(command_) << ",\"node\":" << int{node}
                << ",\"frame\":" << Json(ToString(frame)) << "}\n";
    } else {
      std::cout << "NMT " << command_ << " -> "
                << (node == 0 ? "all nodes" : "node " + std::to_string(node)) << " ("
                << ToString(frame) << ")\n";
    }
    return {};
  }

 private:
  std::string command_;
  std::string node_;
};

}  // namespace

std::unique_ptr<Command> MakeNmtCommand() { return std::make_unique<NmtCommand>(); }

}  // namespace tvs::tvsctl
