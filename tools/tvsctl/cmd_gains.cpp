// tvsctl gains NODE [--kp N] [--ki N] [--kd N]: the position controller's gains, in the layout
// the node's identity says it uses (EPOS2/tvs-gatewayd 0x60FB, EPOS4 0x30A1; docs/tvsctl.md
// "gains").
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {
namespace {

class GainsCommand : public Command {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand("gains", "Read (and with --kp/--ki/--kd write) position gains");
    c->add_option("NODE", node_, "node id")->required();
    c->add_option("--kp", kp_, "proportional gain");
    c->add_option("--ki", ki_, "integral gain");
    c->add_option("--kd", kd_, "derivative gain");
    return c;
  }

  Result<void, Exit> Run(Tool& tool) override {
    GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_, false));
    GW_TRY_ASSIGN(auto link, tool.OpenLink());
    NodeSdo sdo(*link, node, tool.timeout(), true);
    GW_TRY_ASSIGN(const auto vendor, ReadObject(sdo, 0x1018, 1, tool.timeout()));
    GW_TRY_ASSIGN(const auto product, ReadObject(sdo, 0x1018, 2, tool.timeout()));
    const GainLayout layout = DetectGainLayout(LoadLeValue(vendor), LoadLeValue(product));
    const GainObjects g = GainObjectsOf(layout);
    const std::optional<int64_t> wanted[3] = {kp_, ki_, kd_};
    // 0x60FB is INTEGER16 0..32767 on EPOS2 and on tvs-gatewayd (docs/object-dictionary.md).
    const int64_t max = g.size == 2 ? 32767 : 0xFFFFFFFFll;
    for (uint8_t sub = 1; sub <= 3; ++sub) {
      if (const auto& v = wanted[sub - 1]) {
        if (*v < 0 || *v > max) {
          return Unexpected(Exit{2,
                                 "gain " + std::to_string(*v) + " is not in 0.." +
                                     std::to_string(max) + " for " + std::string(g.family)});
        }
        const SdoWriteOp op = g.size == 2 ? WriteU16(g.index, sub, static_cast<uint16_t>(*v))
                                          : WriteU32(g.index, sub, static_cast<uint32_t>(*v));
        GW_TRY(WriteObject(sdo, op.index, op.sub, op.data, tool.timeout()));
      }
    }
    uint32_t values[3] = {};
    for (uint8_t sub = 1; sub <= 3; ++sub) {
      GW_TRY_ASSIGN(const auto bytes, ReadObject(sdo, g.index, sub, tool.timeout()));
      values[sub - 1] = LoadLeValue(bytes);
    }
    if (tool.json()) {
      std::cout << "{\"node\":" << int{node} << ",\"family\":" << Json(g.family)
                << ",\"index\":" << Json(Hex(g.index, 4)) << ",\"kp\":" << values[0]
                << ",\"ki\":" << values[1] << ",\"kd\":" << values[2] << "}\n";
    } else {
      std::cout << "node " << int{node} << " (" << g.family << ", " << Hex(g.index, 4) << "): kp "
                << values[0] << " ki " << values[1] << " kd " << values[2] << "\n";
    }
    return {};
  }

 private:
  std::string node_;
  std::optional<int64_t> kp_, ki_, kd_;
};

}  // namespace

std::unique_ptr<Command> MakeGainsCommand() { return std::make_unique<GainsCommand>(); }

}  // namespace tvs::tvsctl
