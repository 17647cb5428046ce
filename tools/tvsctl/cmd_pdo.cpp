// tvsctl pdo show|map: decode a node's PDO configuration, or map objects into one PDO with the
// CiA 301 procedure (docs/tvsctl.md "pdo").
#include <cstdlib>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "protocol/canopen/pdo.h"
#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {
namespace {

namespace canopen = protocol::canopen;

class PdoCommand : public Command {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* pdo = app.add_subcommand("pdo", "Show or map PDOs");
    pdo->require_subcommand(1);
    show_ = pdo->add_subcommand("show", "Read 0x1400-0x1A03 and decode the mappings");
    show_->add_option("NODE", node_, "node id")->required();
    map_ = pdo->add_subcommand("map", "Map objects: invalidate, sub0=0, entries, sub0=n, validate");
    map_->add_option("NODE", node_, "node id")->required();
    map_->add_option("KIND", kind_, "tpdo | rpdo")
        ->required()
        ->check(CLI::IsMember({"tpdo", "rpdo"}));
    map_->add_option("N", n_, "PDO number 1..4")->required()->check(CLI::Range(1, 4));
    map_->add_option("OBJ", objects_, "INDEX:SUB[/BITS] or NAME[/BITS], up to 8")->required();
    map_->add_option("--transmission", transmission_, "transmission type to set (0..255)")
        ->check(CLI::Range(0, 255));
    return pdo;
  }

  Result<void, Exit> Run(Tool& tool) override { return show_->parsed() ? Show(tool) : Map(tool); }

 private:
  Result<void, Exit> Show(Tool& tool) {
    GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_, false));
    GW_TRY_ASSIGN(auto link, tool.OpenLink());
    NodeSdo sdo(*link, node, tool.timeout(), true);
    std::string json = "[";
    for (PdoKind kind : {PdoKind::kRpdo, PdoKind::kTpdo}) {
      for (uint8_t n = 1; n <= 4; ++n) {
        const uint16_t comm = PdoCommIndex(kind, n);
        const uint16_t map = PdoMapIndex(kind, n);
        auto cob = sdo.Read(comm, 1);
        if (!cob.has_value() && cob.error() != SdoAbort::kTimeout) {
          continue;  // this PDO does not exist on the node
        }
        if (!cob.has_value()) {
          return Unexpected(FromMaster(node,
                                       MasterError{.kind = MasterError::Kind::kNoAnswer,
                                                   .upload = true,
                                                   .index = comm,
                                                   .sub = 1,
                                                   .code = SdoAbort::kTimeout},
                                       tool.timeout()));
        }
        const std::vector<uint8_t> cob_bytes = cob.value();
        GW_TRY_ASSIGN(const auto type_bytes, ReadObject(sdo, comm, 2, tool.timeout()));
        GW_TRY_ASSIGN(const auto count_bytes, ReadObject(sdo, map, 0, tool.timeout()));
        const uint32_t cob_id = LoadLeValue(cob_bytes);
        const uint32_t count = LoadLeValue(count_bytes);
        const std::string name =
            std::string(kind == PdoKind::kRpdo ? "RPDO" : "TPDO") + std::to_string(n);
        std::string line = name + " cob-id " + Hex(cob_id & 0x7FF, 3) +
                           ((cob_id & kPdoInvalid) ? " (invalid)" : " (valid)") + " transmission " +
                           std::to_string(LoadLeValue(type_bytes)) + " entries " +
                           std::to_string(count);
        if (json.size() > 1) {
          json += ",";
        }
        json += "{\"pdo\":" + Json(name) + ",\"cob_id\":" + Json(Hex(cob_id, 8)) +
                ",\"valid\":" + ((cob_id & kPdoInvalid) ? "false" : "true") +
                ",\"transmission\":" + std::to_string(LoadLeValue(type_bytes)) + ",\"entries\":[";
        for (uint8_t s = 1; s <= count && s <= 8; ++s) {
          GW_TRY_ASSIGN(const auto entry_bytes, ReadObject(sdo, map, s, tool.timeout()));
          const uint32_t entry = LoadLeValue(entry_bytes);
          const EdsObject* known = tool.Names().Find(static_cast<uint16_t>(entry >> 16),
                                                     static_cast<uint8_t>(entry >> 8));
          line += "\n  " + DescribeMapEntry(entry) + (known ? "  " + known->name : "");
          json += std::string(s > 1 ? "," : "") + Json(Hex(entry, 8));
        }
        json += "]}";
        if (!tool.json()) {
          std::cout << line << "\n";
        }
      }
    }
    if (tool.json()) {
      std::cout << json << "]\n";
    }
    return {};
  }

  Result<void, Exit> Map(Tool& tool) {
    GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_, false));
    if (n_ < 1 || n_ > 4) {
      return Unexpected(Exit{2, "PDO number " + std::to_string(n_) + " is not 1..4"});
    }
    std::vector<uint32_t> entries;
    for (const std::string& text : objects_) {
      // OBJ = INDEX:SUB[/BITS] or NAME[/BITS]; bits default from the EDS data type.
      std::string obj_text = text;
      std::optional<int> bits;
      if (const size_t slash = text.rfind('/'); slash != std::string::npos) {
        obj_text = text.substr(0, slash);
        bits = std::atoi(text.c_str() + slash + 1);
      }
      GW_TRY_ASSIGN(const EdsObject obj, tool.ResolveObject(obj_text));
      if (!bits) {
        switch (ValueTypeOf(obj.data_type)) {
          case ValueType::kU8:
          case ValueType::kI8:
            bits = 8;
            break;
          case ValueType::kU16:
          case ValueType::kI16:
            bits = 16;
            break;
          case ValueType::kU32:
          case ValueType::kI32:
            bits = 32;
            break;
          default:
            return Unexpected(
                Exit{2, "size of " + text + " unknown: write it as " + obj_text + "/BITS"});
        }
      }
      if (*bits <= 0 || *bits > 64 || *bits % 8 != 0) {
        return Unexpected(Exit{2, "bit length in " + text + " must be 8, 16, 24, ... 64"});
      }
      entries.push_back(
          canopen::PdoMapEntry{obj.index, obj.sub, static_cast<uint8_t>(*bits)}.Encode());
    }
    if (entries.size() > 8) {
      return Unexpected(Exit{2, "at most 8 objects per PDO"});
    }
    std::optional<uint8_t> tt;
    if (transmission_ >= 0) {
      tt = static_cast<uint8_t>(transmission_);
    }
    PdoMapProcedure p(
        kind_ == "rpdo" ? PdoKind::kRpdo : PdoKind::kTpdo, static_cast<uint8_t>(n_), entries, tt);
    return RunOn(tool, node, p);
  }

  CLI::App* show_ = nullptr;
  CLI::App* map_ = nullptr;
  std::string node_;
  std::string kind_;
  int n_ = 1;
  std::vector<std::string> objects_;
  int transmission_ = -1;
};

}  // namespace

std::unique_ptr<Command> MakePdoCommand() { return std::make_unique<PdoCommand>(); }

}  // namespace tvs::tvsctl
