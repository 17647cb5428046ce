// tvsctl compare --node A --node B: the experiment on two (or more) drives one after the
// other, summaries side by side (experiment_run.h, docs/tvsctl.md "compare").
#include <memory>
#include <string>
#include <vector>

#include "tools/tvsctl/command.h"
#include "tools/tvsctl/experiment_run.h"

namespace tvs::tvsctl {
namespace {

class CompareCommand : public Command {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand("compare", "The experiment on two drives, summaries side by side");
    c->add_option("--node", nodes_, "node id (twice: --node A --node B)")
        ->required()
        ->expected(1, 8);
    AddExperimentOptions(c, options_);
    return c;
  }

  Result<void, Exit> Run(Tool& tool) override {
    return RunExperimentCommand(tool, nodes_, options_, /*compare=*/true);
  }

 private:
  std::vector<std::string> nodes_;
  ExperimentOptions options_;
};

}  // namespace

std::unique_ptr<Command> MakeCompareCommand() { return std::make_unique<CompareCommand>(); }

}  // namespace tvs::tvsctl
