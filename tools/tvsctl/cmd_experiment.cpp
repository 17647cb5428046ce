// tvsctl experiment --node N: the paper's positioning experiment on one drive
// (experiment_run.h, docs/tvsctl.md "experiment").
#include <memory>
#include <string>
#include <vector>

#include "tools/tvsctl/command.h"
#include "tools/tvsctl/experiment_run.h"

namespace tvs::tvsctl {
namespace {

class ExperimentCommand : public Command {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand(
        "experiment", "The paper's positioning experiment (profile position) on one drive");
    c->add_option("--node", nodes_, "node id")->required()->expected(1);
    AddExperimentOptions(c, options_);
    return c;
  }

  Result<void, Exit> Run(Tool& tool) override {
    return RunExperimentCommand(tool, nodes_, options_, /*compare=*/false);
  }

 private:
  std::vector<std::string> nodes_;
  ExperimentOptions options_;
};

}  // namespace

std::unique_ptr<Command> MakeExperimentCommand() { return std::make_unique<ExperimentCommand>(); }

}  // namespace tvs::tvsctl
