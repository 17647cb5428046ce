// tvsctl scan: heartbeats/boot-ups heard, plus a 0x1000 probe of ids 1..127 and the identity
// of every node that answered (docs/tvsctl.md "scan").
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "protocol/canopen/nmt.h"
#include "protocol/canopen/sdo_client.h"
#include "tools/tvsctl/command.h"

namespace tvs::tvsctl {
namespace {

namespace canopen = protocol::canopen;
using protocol::CanFrame;
using std::chrono::milliseconds;

std::string_view NmtStateName(canopen::NmtState s) {
  switch (s) {
    case canopen::NmtState::kInitialising:
      return "boot-up";
    case canopen::NmtState::kStopped:
      return "stopped";
    case canopen::NmtState::kOperational:
      return "operational";
    case canopen::NmtState::kPreOperational:
      return "pre-operational";
  }
  return "unknown";
}

class ScanCommand : public Command {
 public:
  CLI::App* Register(CLI::App& app) override {
    auto* c = app.add_subcommand(
        "scan", "List nodes: heartbeats/boot-ups and a 0x1000 probe of ids 1..127");
    c->add_option("--listen-ms", listen_ms_, "How long to listen (at least --timeout-ms)");
    c->add_flag("--no-probe", no_probe_, "Only listen, send nothing");
    return c;
  }

  Result<void, Exit> Run(Tool& tool) override {
    const bool probe = !no_probe_;
    GW_TRY_ASSIGN(auto link, tool.OpenLink());
    std::vector<std::unique_ptr<canopen::SdoClient>> clients;
    std::vector<canopen::SdoClient*> ptrs;
    const auto now = Clock::now();
    if (probe) {
      for (uint8_t id = 1; id <= 127; ++id) {
        clients.push_back(std::make_unique<canopen::SdoClient>(
            canopen::SdoClientConfig{.node_id = id, .timeout = tool.timeout()},
            [&link](const CanFrame& f) { link->Send(f); }));
        clients.back()->StartUpload(0x1000, 0, now);
        ptrs.push_back(clients.back().get());
      }
    }
    const auto deadline =
        now + std::max(milliseconds(listen_ms_), probe ? tool.timeout() : milliseconds(0));
    // No Tick(): a silent id is simply absent, it gets no abort frame.
    link->Pump(
        deadline, [] { return false; }, ptrs, /*tick=*/false);
    std::map<uint8_t, uint32_t> device_types;
    for (auto& c : clients) {
      if (c->done() && c->result()->has_value() && c->result()->value().size() == 4) {
        device_types[c->node_id()] = LoadLeValue(c->result()->value());
      }
    }
    std::map<uint8_t, bool> nodes;
    for (auto& [id, t] : device_types) {
      nodes[id] = true;
    }
    for (auto& [id, s] : link->heartbeats()) {
      nodes[id] = true;
    }
    if (nodes.empty()) {
      return Unexpected(Exit{
          3,
          "scan: no node answered within " +
              std::to_string(std::chrono::duration_cast<milliseconds>(deadline - now).count()) +
              " ms"});
    }
    if (tool.json()) {
      std::cout << "[";
    }
    bool first = true;
    for (auto& [id, unused] : nodes) {
      NodeSdo sdo(*link, id, tool.timeout(), true);
      std::string line = "node " + std::to_string(id);
      std::string json = "{\"node\":" + std::to_string(id);
      if (auto t = device_types.find(id); t != device_types.end()) {
        line += ": device type " + Hex(t->second, 8);
        json += ",\"device_type\":" + Json(Hex(t->second, 8));
        const char* names[] = {"vendor", "product", "revision", "serial"};
        for (uint8_t sub = 1; sub <= 4; ++sub) {
          auto r = sdo.Read(0x1018, sub);
          if (r.has_value()) {
            const std::string v = Hex(LoadLeValue(r.value()), 8);
            line += std::string(", ") + names[sub - 1] + " " + v;
            json += std::string(",\"") + names[sub - 1] + "\":" + Json(v);
          }
        }
      } else {
        line += ": no SDO answer";
      }
      if (auto h = link->heartbeats().find(id); h != link->heartbeats().end()) {
        line += ", heartbeat " + std::string(NmtStateName(h->second));
        json += ",\"nmt\":" + Json(NmtStateName(h->second));
      }
      json += "}";
      if (tool.json()) {
        std::cout << (first ? "" : ",") << json;
      } else {
        std::cout << line << "\n";
      }
      first = false;
    }
    if (tool.json()) {
      std::cout << "]\n";
    }
    return {};
  }

 private:
  int listen_ms_ = 1000;
  bool no_probe_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeScanCommand() { return std::make_unique<ScanCommand>(); }

}  // namespace tvs::tvsctl
