// tvsctl status NODE: decoded statusword, mode, position, following error, error code and the
// last EMCY seen (docs/tvsctl.md "status").
#include <iostream>
#include <memory>
#include <string>

#include "tools/tvsctl/command.h"
#include "tools/tvsctl/statusword.h"

namespace tvs::tvsctl {
namespace {

namespace canopen = protocol::canopen;

class StatusCommand : public Command {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c =
        app.add_subcommand("status", "Decoded statusword, mode, position, following error, EMCY");
    c->add_option("NODE", node_, "node id")->required();
    return c;
  }

  Result<void, Exit> Run(Tool& tool) override {
    GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_, false));
    GW_TRY_ASSIGN(auto link, tool.OpenLink());
    NodeSdo sdo(*link, node, tool.timeout(), true);
    GW_TRY_ASSIGN(const auto sw_bytes, ReadObject(sdo, 0x6041, 0, tool.timeout()));
    const uint16_t sw = static_cast<uint16_t>(LoadLeValue(sw_bytes));
    auto mode_r = sdo.Read(0x6061, 0);
    const int8_t mode =
        mode_r.has_value() && !mode_r.value().empty() ? static_cast<int8_t>(mode_r.value()[0]) : 0;
    auto pos = sdo.Read(0x6064, 0);
    auto ferr = sdo.Read(0x60F4, 0);
    auto err = sdo.Read(0x603F, 0);
    const auto emcy = link->emcys().find(node);
    auto opt_i32 = [](const canopen::SdoTransferResult& r) -> std::string {
      return r.has_value() ? std::to_string(static_cast<int32_t>(LoadLeValue(r.value()))) : "-";
    };
    if (tool.json()) {
      std::cout << "{\"node\":" << int{node} << ",\"statusword\":" << Json(Hex(sw, 4))
                << ",\"state\":" << Json(StateName(DecodeState(sw)))
                << ",\"bits\":" << Json(DescribeBits(sw, mode)) << ",\"mode\":" << int{mode}
                << ",\"mode_name\":" << Json(ModeName(mode))
                << ",\"position\":" << Json(opt_i32(pos))
                << ",\"following_error\":" << Json(opt_i32(ferr)) << ",\"error_code\":"
                << Json(err.has_value() ? Hex(LoadLeValue(err.value()), 4) : "-") << ",\"emcy\":"
                << Json(emcy != link->emcys().end() ? Hex(emcy->second.error_code, 4) : "-")
                << "}\n";
      return {};
    }
    std::cout << "node " << int{node} << "\n"
              << "  statusword       " << DescribeStatusword(sw, mode) << "\n"
              << "  mode             " << int{mode} << " (" << ModeName(mode) << ")\n"
              << "  position         " << opt_i32(pos) << "\n"
              << "  following error  " << opt_i32(ferr) << "\n"
              << "  error code 603F  " << (err.has_value() ? Hex(LoadLeValue(err.value()), 4) : "-")
              << "\n"
              << "  last EMCY        "
              << (emcy != link->emcys().end() ? Hex(emcy->second.error_code, 4) + " register " +
                                                    Hex(emcy->second.error_register, 2)
                                              : std::string("none seen"))
              << "\n";
    return {};
  }

 private:
  std::string node_;
};

}  // namespace

std::unique_ptr<Command> MakeStatusCommand() { return std::make_unique<StatusCommand>(); }

}  // namespace tvs::tvsctl
