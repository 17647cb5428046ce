// tvsctl monitor NODE...: a live line per node (state, mode, target, actual, following error),
// polled by SDO or decoded from the nodes' TPDOs; --csv writes every sample (docs/tvsctl.md
// "monitor").
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "protocol/canopen/pdo.h"
#include "tools/tvsctl/command.h"
#include "tools/tvsctl/statusword.h"

namespace tvs::tvsctl {
namespace {

using protocol::CanFrame;
using std::chrono::milliseconds;

/// One monitor sample; absent values are "-".
struct Sample {
  std::optional<uint16_t> statusword;
  int8_t mode = 0;
  std::string target = "-";
  std::string position = "-";
  std::string following_error = "-";
};

class MonitorPrinter {
 public:
  MonitorPrinter(bool json, std::ofstream* csv) : json_(json), csv_(csv), start_(Clock::now()) {}
  void Print(uint8_t node, const Sample& s) {
    const auto t_ms = std::chrono::duration_cast<milliseconds>(Clock::now() - start_).count();
    const std::string state =
        s.statusword ? std::string(StateName(DecodeState(*s.statusword))) : std::string("-");
    const std::string sw = s.statusword ? Hex(*s.statusword, 4) : std::string("-");
    if (json_) {
      std::cout << "{\"time_ms\":" << t_ms << ",\"node\":" << int{node}
                << ",\"statusword\":" << Json(sw) << ",\"state\":" << Json(state)
                << ",\"mode\":" << int{s.mode} << ",\"target\":" << Json(s.target)
                << ",\"position\":" << Json(s.position)
                << ",\"following_error\":" << Json(s.following_error) << "}\n"
                << std::flush;
    } else {
      std::printf("%8lld ms  node %3d  %-22s %-18s target %10s  actual %10s  ferr %6s\n",
                  static_cast<long long>(t_ms),
                  node,
                  state.c_str(),
                  ModeName(s.mode).c_str(),
                  s.target.c_str(),
                  s.position.c_str(),
                  s.following_error.c_str());
      std::fflush(stdout);
    }
    if (csv_ != nullptr && *csv_) {
      *csv_ << t_ms << "," << int{node} << "," << sw << ",\"" << state << "\"," << int{s.mode}
            << "," << s.target << "," << s.position << "," << s.following_error << "\n";
    }
  }

 private:
  bool json_;
  std::ofstream* csv_;
  Clock::time_point start_;
};

/// monitor --tpdo: reads each node's valid TPDO mappings once, then decodes the TPDOs it
/// hears; a line per node whenever one of its TPDOs arrived in the last period.
Result<void, Exit> MonitorTpdos(Tool& tool,
                                Link& link,
                                const std::vector<uint8_t>& nodes,
                                MonitorPrinter& printer,
                                int period_ms,
                                int count) {
  std::map<uint32_t, std::pair<uint8_t, std::vector<uint32_t>>> tpdos;  // CAN-ID → mapping
  for (uint8_t node : nodes) {
    NodeSdo sdo(link, node, tool.timeout(), true);
    for (uint8_t n = 1; n <= 4; ++n) {
      auto cob = sdo.Read(PdoCommIndex(PdoKind::kTpdo, n), 1);
      if (!cob.has_value() || (LoadLeValue(cob.value()) & kPdoInvalid)) {
        continue;
      }
      GW_TRY_ASSIGN(const auto count_bytes,
                    ReadObject(sdo, PdoMapIndex(PdoKind::kTpdo, n), 0, tool.timeout()));
      std::vector<uint32_t> entries;
      for (uint8_t sub = 1; sub <= LoadLeValue(count_bytes) && sub <= 8; ++sub) {
        GW_TRY_ASSIGN(const auto e,
                      ReadObject(sdo, PdoMapIndex(PdoKind::kTpdo, n), sub, tool.timeout()));
        entries.push_back(LoadLeValue(e));
      }
      tpdos[LoadLeValue(cob.value()) & 0x7FF] = {node, entries};
    }
  }
  if (tpdos.empty()) {
    return Unexpected(Exit{5, "no valid TPDO on the monitored nodes; map one with tvsctl pdo map"});
  }
  std::map<uint8_t, std::map<uint16_t, uint32_t>> values;
  std::map<uint8_t, bool> updated;
  link.set_frame_hook([&](const CanFrame& f) {
    auto it = tpdos.find(f.id);
    if (it == tpdos.end() || f.rtr || f.extended) {
      return;
    }
    for (const PdoValue& v : UnpackPdo(it->second.second, std::span(f.data.data(), f.len))) {
      values[it->second.first][v.index] = v.raw;
    }
    updated[it->second.first] = true;
  });
  for (int i = 0; (count <= 0 || i < count) && !Interrupted();) {
    link.Pump(Clock::now() + milliseconds(std::max(period_ms, 1)), [] { return false; }, {});
    for (auto& [node, fresh] : updated) {
      if (!fresh) {
        continue;
      }
      fresh = false;
      const auto& v = values[node];
      auto text = [&](uint16_t index) {
        auto it = v.find(index);
        return it == v.end() ? std::string("-") : std::to_string(static_cast<int32_t>(it->second));
      };
      Sample s;
      if (auto it = v.find(0x6041); it != v.end()) {
        s.statusword = static_cast<uint16_t>(it->second);
      }
      if (auto it = v.find(0x6061); it != v.end()) {
        s.mode = static_cast<int8_t>(it->second);
      }
      s.target = text(0x607A);
      s.position = text(0x6064);
      s.following_error = text(0x60F4);
      printer.Print(node, s);
      ++i;
    }
  }
  link.set_frame_hook(nullptr);
  return {};
}

class MonitorCommand : public Command {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand("monitor", "Live view: state, target vs actual, following error");
    c->add_option("NODE", nodes_, "node ids")->required();
    c->add_option("--csv", csv_file_, "also write every sample to FILE");
    c->add_option("--period-ms", period_ms_, "time between samples")->check(CLI::Range(0, 60000));
    c->add_option("--count", count_, "stop after N samples (0 = until Ctrl-C)");
    c->add_flag("--tpdo", tpdo_, "Decode the nodes' TPDOs instead of polling by SDO");
    return c;
  }

  Result<void, Exit> Run(Tool& tool) override {
    std::vector<uint8_t> nodes;
    for (const auto& t : nodes_) {
      GW_TRY_ASSIGN(const uint8_t n, ParseNode(t, false));
      nodes.push_back(n);
    }
    GW_TRY_ASSIGN(auto link, tool.OpenLink());
    std::ofstream csv;
    if (!csv_file_.empty()) {
      csv.open(csv_file_);
      if (!csv) {
        return Unexpected(Exit{1, "cannot write " + csv_file_});
      }
      csv << "time_ms,node,statusword,state,mode,target,position,following_error\n";
    }
    MonitorPrinter printer(tool.json(), &csv);
    if (tpdo_) {
      return MonitorTpdos(tool, *link, nodes, printer, period_ms_, count_);
    }
    for (int i = 0; (count_ <= 0 || i < count_) && !Interrupted(); ++i) {
      for (uint8_t node : nodes) {
        NodeSdo sdo(*link, node, tool.timeout(), true);
        GW_TRY_ASSIGN(const auto sw_bytes, ReadObject(sdo, 0x6041, 0, tool.timeout()));
        Sample s;
        s.statusword = static_cast<uint16_t>(LoadLeValue(sw_bytes));
        auto mode_r = sdo.Read(0x6061, 0);
        if (mode_r.has_value() && !mode_r.value().empty()) {
          s.mode = static_cast<int8_t>(mode_r.value()[0]);
        }
        auto value = [&](uint16_t index) -> std::string {
          auto r = sdo.Read(index, 0);
          return r.has_value() ? std::to_string(static_cast<int32_t>(LoadLeValue(r.value()))) : "-";
        };
        s.target = value(0x607A);
        s.position = value(0x6064);
        s.following_error = value(0x60F4);
        printer.Print(node, s);
      }
      link->Pump(Clock::now() + milliseconds(period_ms_), [] { return false; }, {});
    }
    return {};
  }

 private:
  std::vector<std::string> nodes_;
  std::string csv_file_;
  int period_ms_ = 200;
  int count_ = 0;
  bool tpdo_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeMonitorCommand() { return std::make_unique<MonitorCommand>(); }

}  // namespace tvs::tvsctl
