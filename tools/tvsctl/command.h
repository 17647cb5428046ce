// tvsctl's subcommands and its command line. Each subcommand is one Command in its own file
// (cmd_<name>.cpp) and one line in AllCommands() (command.cpp): Register() declares it on the
// CLI11 parser with its options bound to the command's members, Run() does the work once the
// command line parsed. main.cpp only builds the CommandLine, parses and dispatches.
//
// Global options (--can, --timeout-ms, --wait-ms, --json, --eds) are accepted on either side
// of the subcommand: `tvsctl --json --can vcan0 status 7` = `tvsctl status 7 --can vcan0
// --json` (every subcommand falls through to the global options, CLI11 `fallthrough()`).
#pragma once

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "protocol/result.h"
#include "tools/tvsctl/cia402_master.h"
#include "tools/tvsctl/eds_names.h"
#include "tools/tvsctl/runner.h"

namespace tvs::tvsctl {

/// The global options (docs/tvsctl.md).
struct Options {
  std::string can;
  int timeout_ms = 1000;
  int wait_ms = 5000;
  bool json = false;
  std::string eds_file;
  friend bool operator==(const Options&, const Options&) = default;
};

/// What every command gets: the global options, object names, a way onto the bus.
class Tool {
 public:
  explicit Tool(const Options& options) : o_(options) {}

  /// The EDS names: --eds FILE, else tvs-gatewayd's own built-in EDS.
  const EdsNames& Names();
  /// INDEX:SUB or an EDS name → (index, sub, type from the EDS or kAuto); exit 2 if unknown.
  Result<EdsObject, Exit> ResolveObject(const std::string& text);

  Result<std::unique_ptr<Link>, Exit> OpenLink() { return Link::Open(o_.can); }
  std::chrono::milliseconds timeout() const { return std::chrono::milliseconds(o_.timeout_ms); }
  std::chrono::milliseconds wait() const { return std::chrono::milliseconds(o_.wait_ms); }
  bool json() const { return o_.json; }

 private:
  const Options& o_;
  std::optional<EdsNames> eds_;
};

/// One tvsctl subcommand.
class Command {
 public:
  virtual ~Command() = default;
  /// Declares the subcommand on `app` (its name, help and options, bound to this object's
  /// members) and returns it; the command runs when that subcommand was parsed.
  virtual CLI::App* Register(CLI::App& app) = 0;
  virtual Result<void, Exit> Run(Tool& tool) = 0;
};

/// A command that runs one Procedure on one NODE (enable, disable, fault-reset, move, jog,
/// home): Register() adds the NODE positional through AddNode(), Make() builds the procedure.
class ProcedureCommand : public Command {
 public:
  Result<void, Exit> Run(Tool& tool) final;

 protected:
  void AddNode(CLI::App* subcommand);
  virtual std::unique_ptr<Procedure> Make(Tool& tool) = 0;

 private:
  std::string node_;
};

/// Every subcommand, in the order --help lists them. Adding one: a cmd_<name>.cpp defining
/// Make<Name>Command() and one line each in AllCommands()'s declarations and list.
std::vector<std::unique_ptr<Command>> AllCommands();

/// The command line: global options plus the subcommands of `commands`.
class CommandLine {
 public:
  explicit CommandLine(std::vector<std::unique_ptr<Command>> commands);

  /// Parses argv (argv[0] is the program). Returns the command to run, or the exit status
  /// when the command line itself ends the program: 0 after --help, 2 after a usage error,
  /// with the help on `out` or "tvsctl: <what is wrong>" and a pointer to --help on `err`.
  std::variant<Command*, int> Parse(int argc,
                                    const char* const* argv,
                                    std::ostream& out,
                                    std::ostream& err);

  const Options& options() const { return options_; }
  /// The parser (tests read the parsed subcommands' values from it).
  CLI::App& app() { return app_; }

 private:
  Options options_;
  CLI::App app_;
  std::vector<std::unique_ptr<Command>> commands_;
  std::vector<CLI::App*> subcommands_;  // subcommands_[i] is commands_[i]'s
};

// ---- Helpers the commands share --------------------------------------------------------

/// "0x" and `digits` upper-case hex digits.
std::string Hex(uint32_t v, int digits);
/// `s` as a JSON string literal.
std::string Json(std::string_view s);
/// A node id 1..127 (or "all" = 0 when `allow_all`); exit 2 otherwise.
Result<uint8_t, Exit> ParseNode(const std::string& text, bool allow_all);
/// Runs `p` on `node` and prints its result line ("node N: ..." or {"node":N,"result":...}).
Result<void, Exit> RunOn(Tool& tool, uint8_t node, Procedure& p);

}  // namespace tvs::tvsctl
