// tvsctl sdo read|write: one object by SDO, by INDEX:SUB or EDS name (docs/tvsctl.md "sdo").
#include <iostream>
#include <memory>
#include <string>

#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {
namespace {

class SdoCommand : public Command {
 public:
  CLI::App* Register(CLI::App& app) override {
    const auto types = CLI::IsMember({"u8", "u16", "u32", "i8", "i16", "i32", "str", "hex"});
    auto* sdo = app.add_subcommand("sdo", "Read or write an object by SDO");
    sdo->require_subcommand(1);
    read_ = sdo->add_subcommand("read", "Read INDEX:SUB (hex) or an EDS name");
    read_->add_option("NODE", node_, "node id")->required();
    read_->add_option("OBJECT", object_, "INDEX:SUB, e.g. 1008:0, or a name from the EDS")
        ->required();
    read_->add_option("--type", type_, "u8|u16|u32|i8|i16|i32|str|hex (default: from the EDS)")
        ->check(types);
    read_->add_flag("--block", block_, "Use an SDO block upload (with CRC)");
    write_ = sdo->add_subcommand("write", "Write VALUE to INDEX:SUB or an EDS name");
    write_->add_option("NODE", node_, "node id")->required();
    write_->add_option("OBJECT", object_, "INDEX:SUB or a name from the EDS")->required();
    write_->add_option("VALUE", value_, "decimal, 0x-hex, text (str) or bytes (hex)")->required();
    write_->add_option("--type", type_, "u8|u16|u32|i8|i16|i32|str|hex (default: from the EDS)")
        ->check(types);
    write_->add_flag("--block", block_, "Use an SDO block download (with CRC)");
    return sdo;
  }

  Result<void, Exit> Run(Tool& tool) override { return read_->parsed() ? Read(tool) : Write(tool); }

 private:
  Result<void, Exit> Read(Tool& tool) {
    GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_, false));
    GW_TRY_ASSIGN(const EdsObject obj, tool.ResolveObject(object_));
    const ValueType type = type_.empty() ? ValueTypeOf(obj.data_type) : *ParseValueType(type_);
    GW_TRY_ASSIGN(auto link, tool.OpenLink());
    NodeSdo sdo(*link, node, tool.timeout(), tool.json());
    sdo.set_block(block_);
    GW_TRY_ASSIGN(const auto bytes, ReadObject(sdo, obj.index, obj.sub, tool.timeout()));
    const std::string value = FormatValue(type, bytes);
    if (tool.json()) {
      std::string hex;
      for (uint8_t b : bytes) {
        hex += Hex(b, 2).substr(2);
      }
      std::cout << "{\"node\":" << int{node} << ",\"index\":" << Json(Hex(obj.index, 4))
                << ",\"sub\":" << int{obj.sub} << ",\"name\":" << Json(obj.name)
                << ",\"type\":" << Json(Name(type)) << ",\"bytes\":" << Json(hex)
                << ",\"value\":" << Json(value) << "}\n";
    } else {
      std::cout << value << "\n";
    }
    return {};
  }

  Result<void, Exit> Write(Tool& tool) {
    GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_, false));
    GW_TRY_ASSIGN(const EdsObject obj, tool.ResolveObject(object_));
    const ValueType type = type_.empty() ? ValueTypeOf(obj.data_type) : *ParseValueType(type_);
    auto bytes = EncodeValue(type, value_);
    if (!bytes.has_value()) {
      return Unexpected(Exit{2, bytes.error()});
    }
    GW_TRY_ASSIGN(auto link, tool.OpenLink());
    NodeSdo sdo(*link, node, tool.timeout(), tool.json());
    sdo.set_block(block_);
    GW_TRY(WriteObject(sdo, obj.index, obj.sub, bytes.value(), tool.timeout()));
    if (tool.json()) {
      std::cout << "{\"node\":" << int{node} << ",\"index\":" << Json(Hex(obj.index, 4))
                << ",\"sub\":" << int{obj.sub} << ",\"written\":true}\n";
    } else {
      std::cout << "ok\n";
    }
    return {};
  }

  CLI::App* read_ = nullptr;
  CLI::App* write_ = nullptr;
  std::string node_;
  std::string object_;
  std::string value_;
  std::string type_;
  bool block_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeSdoCommand() { return std::make_unique<SdoCommand>(); }

}  // namespace tvs::tvsctl
