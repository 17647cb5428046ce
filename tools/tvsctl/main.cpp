// tvsctl: CiA 402 master CLI (docs/tvsctl.md). The command line is parsed with CLI11 (the
// only place exceptions are used, caught in main); every bus interaction then goes through a
// tiny synchronous runner over SocketCanBus: poll(2) on the socket with the next deadline of
// the SdoClient, which (like the Procedures in cia402_master.h) does no I/O itself.
//
// Exit codes: 0 ok, 1 environment error (CAN interface, file), 2 bad usage, 3 a node did not
// answer, 4 SDO abort, 5 the drive did not do what was asked (state, target, homing).
#include <poll.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "gateway/socketcan_bus.h"
#include "plot/svg_plot.h"
#include "protocol/canopen/emcy.h"
#include "protocol/canopen/nmt.h"
#include "protocol/canopen/pdo.h"
#include "protocol/canopen/sdo_client.h"
#include "tools/tvsctl/cia402_master.h"
#include "tools/tvsctl/eds_names.h"
#include "tools/tvsctl/experiment.h"
#include "tools/tvsctl/statusword.h"

namespace tvs::tvsctl {
namespace {

namespace canopen = protocol::canopen;
using protocol::CanFrame;
using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_interrupted = 0;
void OnSigint(int) { g_interrupted = 1; }

std::string Hex(uint32_t v, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", digits, v);
  return buf;
}

std::string Json(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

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

struct Options {
  std::string can;
  int timeout_ms = 1000;
  int wait_ms = 5000;
  bool json = false;
  std::string eds_file;
};

/// A failure that ends the program: message (printed as "tvsctl: <message>") and exit code.
struct Exit {
  int code = 1;
  std::string message;
};

/// The bus side of the runner: one raw socket, what it has seen (heartbeats, EMCYs), and
/// Pump(), which dispatches frames to SDO clients until a deadline or a condition.
class Link {
 public:
  static Result<std::unique_ptr<Link>, Exit> Open(const Options& options) {
    auto bus = gateway::SocketCanBus::Open(options.can);
    if (!bus.has_value()) {
      return Unexpected(
          Exit{1, "cannot open CAN interface " + options.can + ": " + bus.error().Describe()});
    }
    auto link = std::unique_ptr<Link>(new Link);
    link->bus_ = std::move(bus).value();
    return link;
  }

  void Send(const CanFrame& frame) { bus_->Send(frame); }

  /// Receives and dispatches frames until `done()` or `deadline`; SDO clients in `clients`
  /// get their frames and Tick() calls (when `tick`).
  void Pump(Clock::time_point deadline,
            const std::function<bool()>& done,
            std::span<canopen::SdoClient* const> clients,
            bool tick = true) {
    while (!done() && !g_interrupted) {
      Clock::time_point next = deadline;
      for (auto* c : clients) {
        if (tick && c->NextDeadline() && *c->NextDeadline() < next) {
          next = *c->NextDeadline();
        }
      }
      const auto now = Clock::now();
      if (now >= deadline) {
        return;
      }
      pollfd pfd{bus_->fd(), static_cast<short>(POLLIN | (bus_->tx_pending() ? POLLOUT : 0)), 0};
      const auto wait = std::chrono::duration_cast<milliseconds>(next - now).count();
      ::poll(&pfd, 1, static_cast<int>(std::max<int64_t>(0, wait) + 1));
      if (pfd.revents & POLLOUT) {
        bus_->FlushTx();
      }
      for (;;) {
        auto rx = bus_->Receive();
        if (!rx.has_value() || !rx.value().has_value()) {
          break;
        }
        const auto* frame = std::get_if<gateway::ReceivedFrame>(&*rx.value());
        if (frame == nullptr) {
          continue;
        }
        Observe(frame->frame);
        for (auto* c : clients) {
          c->OnFrame(frame->frame, Clock::now());
        }
      }
      if (tick) {
        for (auto* c : clients) {
          c->Tick(Clock::now());
        }
      }
    }
  }

  std::map<uint8_t, canopen::NmtState>& heartbeats() { return heartbeats_; }
  std::map<uint8_t, canopen::EmcyMessage>& emcys() { return emcys_; }
  void set_frame_hook(std::function<void(const CanFrame&)> hook) { hook_ = std::move(hook); }

 private:
  Link() = default;
  void Observe(const CanFrame& f) {
    if (f.extended) {
      return;
    }
    if (f.id > 0x700 && f.id <= 0x77F) {
      auto ec = canopen::DecodeErrorControl(f);
      if (ec.has_value()) {
        heartbeats_[ec->node_id] = ec->state;
      }
    } else if (f.id > 0x080 && f.id <= 0x0FF) {
      auto e = canopen::DecodeEmcy(f);
      if (e.has_value()) {
        emcys_[static_cast<uint8_t>(f.id - 0x80)] = e.value();
      }
    }
    if (hook_) {
      hook_(f);
    }
  }

  std::unique_ptr<gateway::SocketCanBus> bus_;
  std::map<uint8_t, canopen::NmtState> heartbeats_;
  std::map<uint8_t, canopen::EmcyMessage> emcys_;
  std::function<void(const CanFrame&)> hook_;
};

/// SdoExecutor over the Link for one node.
class NodeSdo : public SdoExecutor {
 public:
  NodeSdo(Link& link, uint8_t node, milliseconds timeout, bool json)
      : link_(link),
        client_(canopen::SdoClientConfig{.node_id = node, .timeout = timeout},
                [this](const CanFrame& f) { link_.Send(f); }),
        json_(json) {}

  Result<std::vector<uint8_t>, SdoAbort> Read(uint16_t index, uint8_t sub) override {
    if (block_) {
      client_.StartBlockUpload(index, sub, Clock::now());
    } else {
      client_.StartUpload(index, sub, Clock::now());
    }
    return Finish();
  }
  Result<void, SdoAbort> Write(uint16_t index,
                               uint8_t sub,
                               std::span<const uint8_t> data) override {
    if (block_) {
      client_.StartBlockDownload(index, sub, data, Clock::now());
    } else {
      client_.StartDownload(index, sub, data, Clock::now());
    }
    auto r = Finish();
    if (!r.has_value()) {
      return Unexpected(r.error());
    }
    return {};
  }
  void Wait(milliseconds duration) override {
    canopen::SdoClient* none[] = {&client_};
    link_.Pump(
        Clock::now() + duration, [] { return false; }, none);
  }
  TimePoint Now() override { return Clock::now(); }
  void Progress(const std::string& line) override {
    if (!json_) {
      std::cout << line << "\n" << std::flush;
    }
  }
  uint8_t node() const { return client_.node_id(); }
  /// Use block transfers for the following reads/writes (sdo read/write --block).
  void set_block(bool block) { block_ = block; }

 private:
  canopen::SdoTransferResult Finish() {
    canopen::SdoClient* clients[] = {&client_};
    link_.Pump(
        Clock::time_point::max(), [this] { return client_.done(); }, clients);
    if (!client_.done()) {  // interrupted
      client_.Abort(SdoAbort::kGeneral);
    }
    return client_.TakeResult().value();
  }

  Link& link_;
  canopen::SdoClient client_;
  bool json_;
  bool block_ = false;
};

Exit FromMaster(uint8_t node, const MasterError& e, milliseconds timeout) {
  return Exit{ExitCode(e), "node " + std::to_string(node) + ": " + Describe(e, timeout)};
}

/// One SDO read/write as a MasterError-producing call (for the plain commands).
Result<std::vector<uint8_t>, Exit> ReadObject(
    SdoExecutor& exec, uint8_t node, uint16_t index, uint8_t sub, milliseconds timeout) {
  auto r = exec.Read(index, sub);
  if (!r.has_value()) {
    return Unexpected(FromMaster(
        node,
        MasterError{.kind = r.error() == SdoAbort::kTimeout ? MasterError::Kind::kNoAnswer
                                                            : MasterError::Kind::kAbort,
                    .upload = true,
                    .index = index,
                    .sub = sub,
                    .code = r.error()},
        timeout));
  }
  return std::move(r).value();
}

Result<std::vector<uint8_t>, Exit> ReadObject(NodeSdo& sdo,
                                              uint16_t index,
                                              uint8_t sub,
                                              milliseconds timeout) {
  return ReadObject(sdo, sdo.node(), index, sub, timeout);
}

Result<void, Exit> WriteObject(NodeSdo& sdo,
                               uint16_t index,
                               uint8_t sub,
                               std::span<const uint8_t> data,
                               milliseconds timeout) {
  auto r = sdo.Write(index, sub, data);
  if (!r.has_value()) {
    return Unexpected(FromMaster(
        sdo.node(),
        MasterError{.kind = r.error() == SdoAbort::kTimeout ? MasterError::Kind::kNoAnswer
                                                            : MasterError::Kind::kAbort,
                    .upload = false,
                    .index = index,
                    .sub = sub,
                    .code = r.error()},
        timeout));
  }
  return {};
}

class Tool {
 public:
  explicit Tool(Options& options) : o_(options) {}

  const EdsNames& Names() {
    if (!o_.eds_file.empty() && !eds_) {
      std::ifstream in(o_.eds_file);
      std::stringstream ss;
      ss << in.rdbuf();
      eds_ = EdsNames::Parse(ss.str());
    }
    return eds_ ? *eds_ : EdsNames::Builtin();
  }

  /// INDEX:SUB or an EDS name → (index, sub, type from the EDS or kAuto).
  Result<EdsObject, Exit> ResolveObject(const std::string& text) {
    if (auto is = ParseIndexSub(text)) {
      EdsObject o{is->first, is->second, "", 0, false};
      if (const EdsObject* known = Names().Find(is->first, is->second)) {
        o = *known;
      }
      return o;
    }
    auto found = Names().Find(text);
    if (!found.has_value()) {
      return Unexpected(Exit{2, found.error()});
    }
    return found.value();
  }

  Result<std::unique_ptr<Link>, Exit> OpenLink() { return Link::Open(o_); }
  milliseconds timeout() const { return milliseconds(o_.timeout_ms); }
  milliseconds wait() const { return milliseconds(o_.wait_ms); }
  bool json() const { return o_.json; }

 private:
  Options& o_;
  std::optional<EdsNames> eds_;
};

// ---- Commands ------------------------------------------------------------------------------

Result<void, Exit> CmdScan(Tool& tool, int listen_ms, bool probe) {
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
      now + std::max(milliseconds(listen_ms), probe ? tool.timeout() : milliseconds(0));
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
    return Unexpected(
        Exit{3,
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

Result<uint8_t, Exit> ParseNode(const std::string& text, bool allow_all) {
  if (allow_all && text == "all") {
    return uint8_t{0};
  }
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 0);
  if (end == text.c_str() || *end != '\0' || v < 1 || v > 127) {
    return Unexpected(Exit{2,
                           "node '" + text + "' is not a node id 1..127" +
                               (allow_all ? std::string(" or 'all'") : std::string())});
  }
  return static_cast<uint8_t>(v);
}

Result<void, Exit> CmdNmt(Tool& tool, const std::string& command, const std::string& node_text) {
  static const std::map<std::string, canopen::NmtCommand> kCommands = {
      {"start", canopen::NmtCommand::kStart},
      {"stop", canopen::NmtCommand::kStop},
      {"preop", canopen::NmtCommand::kEnterPreOperational},
      {"reset", canopen::NmtCommand::kResetNode},
      {"reset-comm", canopen::NmtCommand::kResetCommunication}};
  GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_text, true));
  GW_TRY_ASSIGN(auto link, tool.OpenLink());
  const CanFrame frame = canopen::EncodeNmtCommand(kCommands.at(command), node);
  link->Send(frame);
  // Let the socket drain before the process exits.
  link->Pump(Clock::now() + milliseconds(20), [] { return false; }, {});
  if (tool.json()) {
    std::cout << "{\"nmt\":" << Json(command) << ",\"node\":" << int{node}
              << ",\"frame\":" << Json(ToString(frame)) << "}\n";
  } else {
    std::cout << "NMT " << command << " -> "
              << (node == 0 ? "all nodes" : "node " + std::to_string(node)) << " ("
              << ToString(frame) << ")\n";
  }
  return {};
}

Result<void, Exit> CmdSdoRead(Tool& tool,
                              const std::string& node_text,
                              const std::string& object,
                              const std::string& type_text,
                              bool block) {
  GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_text, false));
  GW_TRY_ASSIGN(const EdsObject obj, tool.ResolveObject(object));
  ValueType type = ValueTypeOf(obj.data_type);
  if (!type_text.empty()) {
    type = *ParseValueType(type_text);
  }
  GW_TRY_ASSIGN(auto link, tool.OpenLink());
  NodeSdo sdo(*link, node, tool.timeout(), tool.json());
  sdo.set_block(block);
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

Result<void, Exit> CmdSdoWrite(Tool& tool,
                               const std::string& node_text,
                               const std::string& object,
                               const std::string& value,
                               const std::string& type_text,
                               bool block) {
  GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_text, false));
  GW_TRY_ASSIGN(const EdsObject obj, tool.ResolveObject(object));
  ValueType type = ValueTypeOf(obj.data_type);
  if (!type_text.empty()) {
    type = *ParseValueType(type_text);
  }
  auto bytes = EncodeValue(type, value);
  if (!bytes.has_value()) {
    return Unexpected(Exit{2, bytes.error()});
  }
  GW_TRY_ASSIGN(auto link, tool.OpenLink());
  NodeSdo sdo(*link, node, tool.timeout(), tool.json());
  sdo.set_block(block);
  GW_TRY(WriteObject(sdo, obj.index, obj.sub, bytes.value(), tool.timeout()));
  if (tool.json()) {
    std::cout << "{\"node\":" << int{node} << ",\"index\":" << Json(Hex(obj.index, 4))
              << ",\"sub\":" << int{obj.sub} << ",\"written\":true}\n";
  } else {
    std::cout << "ok\n";
  }
  return {};
}

Result<void, Exit> RunOn(Tool& tool, uint8_t node, Procedure& p) {
  GW_TRY_ASSIGN(auto link, tool.OpenLink());
  NodeSdo sdo(*link, node, tool.timeout(), tool.json());
  auto r = RunProcedure(p, sdo);
  if (!r.has_value()) {
    return Unexpected(FromMaster(node, r.error(), tool.timeout()));
  }
  if (tool.json()) {
    std::cout << "{\"node\":" << int{node} << ",\"result\":" << Json(r.value()) << "}\n";
  } else {
    std::cout << "node " << int{node} << ": " << r.value() << "\n";
  }
  return {};
}

Result<void, Exit> CmdPdoShow(Tool& tool, const std::string& node_text) {
  GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_text, false));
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
        const EdsObject* known =
            tool.Names().Find(static_cast<uint16_t>(entry >> 16), static_cast<uint8_t>(entry >> 8));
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

Result<void, Exit> CmdPdoMap(Tool& tool,
                             const std::string& node_text,
                             const std::string& kind_text,
                             int n,
                             const std::vector<std::string>& objects,
                             int transmission) {
  GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_text, false));
  if (n < 1 || n > 4) {
    return Unexpected(Exit{2, "PDO number " + std::to_string(n) + " is not 1..4"});
  }
  std::vector<uint32_t> entries;
  for (const std::string& text : objects) {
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
  if (transmission >= 0) {
    tt = static_cast<uint8_t>(transmission);
  }
  PdoMapProcedure p(
      kind_text == "rpdo" ? PdoKind::kRpdo : PdoKind::kTpdo, static_cast<uint8_t>(n), entries, tt);
  return RunOn(tool, node, p);
}

Result<void, Exit> CmdStatus(Tool& tool, const std::string& node_text) {
  GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_text, false));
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
              << ",\"mode_name\":" << Json(ModeName(mode)) << ",\"position\":" << Json(opt_i32(pos))
              << ",\"following_error\":" << Json(opt_i32(ferr)) << ",\"error_code\":"
              << Json(err.has_value() ? Hex(LoadLeValue(err.value()), 4) : "-") << ",\"emcy\":"
              << Json(emcy != link->emcys().end() ? Hex(emcy->second.error_code, 4) : "-") << "}\n";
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
  for (int i = 0; (count <= 0 || i < count) && !g_interrupted;) {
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

Result<void, Exit> CmdMonitor(Tool& tool,
                              const std::vector<std::string>& node_texts,
                              const std::string& csv_file,
                              int period_ms,
                              int count,
                              bool tpdo) {
  std::vector<uint8_t> nodes;
  for (const auto& t : node_texts) {
    GW_TRY_ASSIGN(const uint8_t n, ParseNode(t, false));
    nodes.push_back(n);
  }
  GW_TRY_ASSIGN(auto link, tool.OpenLink());
  std::ofstream csv;
  if (!csv_file.empty()) {
    csv.open(csv_file);
    if (!csv) {
      return Unexpected(Exit{1, "cannot write " + csv_file});
    }
    csv << "time_ms,node,statusword,state,mode,target,position,following_error\n";
  }
  MonitorPrinter printer(tool.json(), &csv);
  if (tpdo) {
    return MonitorTpdos(tool, *link, nodes, printer, period_ms, count);
  }
  for (int i = 0; (count <= 0 || i < count) && !g_interrupted; ++i) {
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
    link->Pump(Clock::now() + milliseconds(period_ms), [] { return false; }, {});
  }
  return {};
}

Result<void, Exit> CmdGains(Tool& tool,
                            const std::string& node_text,
                            std::optional<int64_t> kp,
                            std::optional<int64_t> ki,
                            std::optional<int64_t> kd) {
  GW_TRY_ASSIGN(const uint8_t node, ParseNode(node_text, false));
  GW_TRY_ASSIGN(auto link, tool.OpenLink());
  NodeSdo sdo(*link, node, tool.timeout(), true);
  GW_TRY_ASSIGN(const auto vendor, ReadObject(sdo, 0x1018, 1, tool.timeout()));
  GW_TRY_ASSIGN(const auto product, ReadObject(sdo, 0x1018, 2, tool.timeout()));
  const GainLayout layout = DetectGainLayout(LoadLeValue(vendor), LoadLeValue(product));
  const GainObjects g = GainObjectsOf(layout);
  const std::optional<int64_t> wanted[3] = {kp, ki, kd};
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

// ---- experiment / compare (docs/tvsctl.md "experiment") -----------------------------------

struct ExperimentOptions {
  std::vector<double> moves_deg;
  int runs = 5;
  uint32_t counts_per_rev = 4096;
  std::optional<uint32_t> velocity_rpm;
  std::optional<uint32_t> acceleration_rpm_s;
  int sample_ms = 5;  // TPDO event timer, or SDO poll period
  bool sdo_poll = false;
  int settle_ms = 100;       // docs/simulator.md: count unchanged 100 ms ends the record
  int max_record_ms = 3000;  // ... or 3 s (settled = false)
  std::string csv_file;
  std::string plot_file;
};

/// TPDO used for the samples: TPDO4, unused by the node's defaults (CiA 402 masters such as
/// ros2_canopen configure TPDO1-3), mapped with statusword + position actual.
constexpr uint8_t kExperimentTpdo = 4;

/// SdoExecutor that records the move as it goes: the set-point instant (the controlword write
/// with bit 4, the master's STT) starts the record; with SDO polling, every 0x6064 read after
/// it is a sample.
class RecordingSdo : public SdoExecutor {
 public:
  explicit RecordingSdo(NodeSdo& inner) : inner_(inner) {}
  Result<std::vector<uint8_t>, SdoAbort> Read(uint16_t index, uint8_t sub) override {
    auto r = inner_.Read(index, sub);
    if (r.has_value() && recording_ && poll_samples_ && sub == 0) {
      if (index == 0x6064) {
        Add(static_cast<int32_t>(LoadLeValue(r.value())));
      } else if (index == 0x6041) {
        target_reached_ = (LoadLeValue(r.value()) & 0x0400) != 0;
      }
    }
    return r;
  }
  Result<void, SdoAbort> Write(uint16_t index,
                               uint8_t sub,
                               std::span<const uint8_t> data) override {
    const bool set_point = index == 0x6040 && sub == 0 && !data.empty() && (data[0] & 0x10);
    if (set_point) {
      t0_ = Clock::now();
    }
    auto r = inner_.Write(index, sub, data);
    if (set_point && r.has_value()) {
      recording_ = true;
    }
    return r;
  }
  void Wait(milliseconds d) override { inner_.Wait(d); }
  TimePoint Now() override { return inner_.Now(); }

  /// Starts a move from position `p0`; `poll`: samples come from 0x6064 reads.
  void Arm(int32_t p0, bool poll) {
    p0_ = p0;
    poll_samples_ = poll;
    recording_ = false;
    target_reached_ = false;
    samples_.clear();
  }
  void Add(int32_t position) {
    if (recording_) {
      samples_.push_back(MoveSample{ElapsedMs(), position - p0_});
    }
  }
  double ElapsedMs() const {
    return std::chrono::duration<double, std::milli>(Clock::now() - t0_).count();
  }
  bool recording() const { return recording_; }
  /// Statusword bit 10 as last seen (TPDO or 0x6041 poll) since the set-point.
  bool target_reached() const { return target_reached_; }
  void set_target_reached(bool v) { target_reached_ = recording_ && v; }
  int32_t p0() const { return p0_; }
  std::vector<MoveSample>& samples() { return samples_; }

 private:
  NodeSdo& inner_;
  Clock::time_point t0_{};
  int32_t p0_ = 0;
  bool poll_samples_ = false;
  bool recording_ = false;
  bool target_reached_ = false;
  std::vector<MoveSample> samples_;
};

struct ExperimentRun {
  uint8_t node = 0;
  std::string sampling;  // "tpdo4 every N ms" / "sdo polling"
  std::vector<MoveMetrics> moves;
};

Result<void, Exit> RunProc(NodeSdo& sdo, SdoExecutor& exec, Procedure& p, milliseconds timeout) {
  auto r = RunProcedure(p, exec);
  if (!r.has_value()) {
    return Unexpected(FromMaster(sdo.node(), r.error(), timeout));
  }
  return {};
}

Result<ExperimentRun, Exit> RunExperiment(Tool& tool,
                                          Link& link,
                                          uint8_t node,
                                          const ExperimentOptions& eo) {
  NodeSdo sdo(link, node, tool.timeout(), /*json=*/true);
  RecordingSdo rec(sdo);
  ExperimentRun run;
  run.node = node;
  {
    EnableProcedure enable(Cia402State::kOperationEnabled, tool.wait());
    GW_TRY(RunProc(sdo, sdo, enable, tool.timeout()));
  }
  // TPDO4 = statusword + position actual, event timer = the sample period, NMT operational.
  // A drive that refuses the mapping (abort) is sampled by SDO polling instead.
  std::optional<uint32_t> tpdo_cob;
  if (!eo.sdo_poll) {
    PdoMapProcedure map(PdoKind::kTpdo, kExperimentTpdo, {0x60410010u, 0x60640020u}, uint8_t{255});
    auto mapped = RunProcedure(map, sdo);
    if (mapped.has_value()) {
      const SdoWriteOp timer = WriteU16(
          PdoCommIndex(PdoKind::kTpdo, kExperimentTpdo), 5, static_cast<uint16_t>(eo.sample_ms));
      GW_TRY(WriteObject(sdo, timer.index, timer.sub, timer.data, tool.timeout()));
      GW_TRY_ASSIGN(
          const auto cob,
          ReadObject(sdo, PdoCommIndex(PdoKind::kTpdo, kExperimentTpdo), 1, tool.timeout()));
      tpdo_cob = LoadLeValue(cob);
      link.Send(canopen::EncodeNmtCommand(canopen::NmtCommand::kStart, node));
    } else if (mapped.error().kind == MasterError::Kind::kNoAnswer) {
      return Unexpected(FromMaster(node, mapped.error(), tool.timeout()));
    }
  }
  run.sampling = tpdo_cob ? "TPDO" + std::to_string(kExperimentTpdo) + " every " +
                                std::to_string(eo.sample_ms) + " ms"
                          : "SDO polling";
  if (tpdo_cob) {
    const uint32_t id = *tpdo_cob & 0x7FF;
    link.set_frame_hook([&rec, id](const CanFrame& f) {
      if (f.id != id || f.extended || f.rtr || f.len < 6) {
        return;
      }
      rec.set_target_reached((f.data[1] & 0x04) != 0);  // statusword bit 10
      rec.Add(static_cast<int32_t>(LoadLeValue(std::span(f.data.data() + 2, 4))));
    });
  }
  for (const double deg : eo.moves_deg) {
    for (int r = 0; r < eo.runs && !g_interrupted; ++r) {
      GW_TRY_ASSIGN(const auto p0_bytes, ReadObject(sdo, 0x6064, 0, tool.timeout()));
      const int32_t p0 = static_cast<int32_t>(LoadLeValue(p0_bytes));
      rec.Arm(p0, !tpdo_cob);
      // Absolute target = start + Nr: the same travel on every drive, whatever its relative
      // base (0x60F2) and wherever the previous move stopped.
      const int32_t target = p0 + ReferenceCounts(deg, eo.counts_per_rev);
      MoveProcedure move(MoveParams{.target = target,
                                    .relative = false,
                                    .velocity_rpm = eo.velocity_rpm,
                                    .acceleration_rpm_s = eo.acceleration_rpm_s,
                                    .timeout = tool.wait(),
                                    .wait_target = false});
      GW_TRY(RunProc(sdo, rec, move, tool.timeout()));
      bool settled = false;
      for (;;) {
        const double now_ms = rec.ElapsedMs();
        // Quiet for the settle window and the motion over: target reached, or (a controller
        // that stops outside the position window never says so) the profile generator done,
        // position demand 0x6062 = target. A drive without 0x6062 (abort): quiet is enough.
        if (RecordSettled(rec.samples(), now_ms, /*motion_over=*/true, eo.settle_ms)) {
          bool over = rec.target_reached();
          if (!over) {
            auto demand = sdo.Read(0x6062, 0);
            if (!demand.has_value() && demand.error() == SdoAbort::kTimeout) {
              GW_TRY(ReadObject(sdo, 0x6062, 0, tool.timeout()));  // exit 3, naming it
            }
            over =
                !demand.has_value() || static_cast<int32_t>(LoadLeValue(demand.value())) == target;
          }
          if (over) {
            settled = true;
            break;
          }
        }
        if (now_ms >= eo.max_record_ms || g_interrupted) {
          break;
        }
        if (!tpdo_cob) {  // RecordingSdo takes the sample and bit 10
          GW_TRY(ReadObject(rec, node, 0x6041, 0, tool.timeout()));
          GW_TRY(ReadObject(rec, node, 0x6064, 0, tool.timeout()));
        }
        sdo.Wait(milliseconds(eo.sample_ms));
      }
      GW_TRY_ASSIGN(const auto end_bytes, ReadObject(sdo, 0x6064, 0, tool.timeout()));
      MoveMetrics m = AnalyzeMove(deg,
                                  eo.counts_per_rev,
                                  std::move(rec.samples()),
                                  static_cast<int32_t>(LoadLeValue(end_bytes)) - p0);
      m.run = r;
      m.settled = settled;
      run.moves.push_back(std::move(m));
    }
  }
  link.set_frame_hook(nullptr);
  if (tpdo_cob) {  // leave TPDO4 as it was found: invalid
    const SdoWriteOp off =
        WriteU32(PdoCommIndex(PdoKind::kTpdo, kExperimentTpdo), 1, *tpdo_cob | kPdoInvalid);
    GW_TRY(WriteObject(sdo, off.index, off.sub, off.data, tool.timeout()));
  }
  if (g_interrupted) {
    return Unexpected(Exit{130, "interrupted"});
  }
  return run;
}

Result<void, Exit> WriteExperimentFiles(const ExperimentOptions& eo,
                                        const std::vector<ExperimentRun>& runs) {
  if (!eo.csv_file.empty()) {
    std::ofstream csv(eo.csv_file);
    if (!csv) {
      return Unexpected(Exit{1, "cannot write " + eo.csv_file});
    }
    csv << "node,target_deg,run,time_ms,counts\n";
    for (const ExperimentRun& run : runs) {
      for (const MoveMetrics& m : run.moves) {
        for (const MoveSample& s : m.samples) {
          char line[96];
          std::snprintf(line,
                        sizeof line,
                        "%d,%g,%d,%.3f,%d\n",
                        run.node,
                        m.target_deg,
                        m.run,
                        s.time_ms,
                        s.counts);
          csv << line;
        }
      }
    }
    if (!csv) {
      return Unexpected(Exit{1, "cannot write " + eo.csv_file});
    }
  }
  if (!eo.plot_file.empty()) {
    // Position in degrees against time from the set-point, one line per move (Fig. 6).
    plot::PlotSpec spec;
    spec.title = "tvsctl experiment: position after the set-point";
    spec.x_label = "time since set-point [ms]";
    spec.y_label = "position [deg]";
    for (const ExperimentRun& run : runs) {
      for (const MoveMetrics& m : run.moves) {
        plot::PlotSeries series;
        char label[64];
        std::snprintf(label, sizeof label, "node %d %g deg run %d", run.node, m.target_deg, m.run);
        series.label = label;
        for (const MoveSample& s : m.samples) {
          series.x.push_back(s.time_ms);
          series.y.push_back(s.counts * 360.0 / eo.counts_per_rev);
        }
        spec.series.push_back(std::move(series));
      }
    }
    std::ofstream out(eo.plot_file);
    out << plot::RenderSvg(spec);
    if (!out) {
      return Unexpected(Exit{1, "cannot write " + eo.plot_file});
    }
  }
  return {};
}

std::string RunJson(const ExperimentRun& run) {
  std::string json = "{\"node\":" + std::to_string(run.node) +
                     ",\"sampling\":" + Json(run.sampling) + ",\"moves\":[";
  for (size_t i = 0; i < run.moves.size(); ++i) {
    json += (i ? "," : "") + MoveJson(run.moves[i]);
  }
  return json + "],\"summary\":" + SummaryJson(Summarize(run.moves)) + "}";
}

Result<void, Exit> CmdExperiment(Tool& tool,
                                 const std::vector<std::string>& node_texts,
                                 const std::string& moves_text,
                                 ExperimentOptions eo,
                                 bool compare) {
  std::vector<uint8_t> nodes;
  for (const auto& t : node_texts) {
    GW_TRY_ASSIGN(const uint8_t n, ParseNode(t, false));
    nodes.push_back(n);
  }
  if (compare && nodes.size() < 2) {
    return Unexpected(Exit{2, "compare needs two nodes: --node A --node B"});
  }
  if (!compare && nodes.size() != 1) {
    return Unexpected(Exit{2, "experiment takes one --node (use compare for two)"});
  }
  eo.moves_deg = ParseMoveList(moves_text);
  if (eo.moves_deg.empty()) {
    return Unexpected(Exit{2, "--moves '" + moves_text + "' is not a list like 1,5,15,90,360"});
  }
  GW_TRY_ASSIGN(auto link, tool.OpenLink());
  std::vector<ExperimentRun> runs;
  for (uint8_t node : nodes) {  // one after the other: each drive alone on the bus's load
    GW_TRY_ASSIGN(ExperimentRun run, RunExperiment(tool, *link, node, eo));
    runs.push_back(std::move(run));
  }
  GW_TRY(WriteExperimentFiles(eo, runs));
  if (tool.json()) {
    if (!compare) {
      std::cout << RunJson(runs[0]) << "\n";
      return {};
    }
    std::cout << "{\"nodes\":[";
    for (size_t i = 0; i < runs.size(); ++i) {
      std::cout << (i ? "," : "") << RunJson(runs[i]);
    }
    std::cout << "]}\n";
    return {};
  }
  std::vector<ExperimentSummary> summaries;
  for (const ExperimentRun& run : runs) {
    const ExperimentSummary s = Summarize(run.moves);
    summaries.push_back(s);
    std::cout << "node " << int{run.node} << " (" << run.sampling << ", " << eo.counts_per_rev
              << " counts/rev)\n"
              << FormatTable(run.moves);
    if (!compare) {
      std::printf(
          "max error %.2f %% (%d counts), max positioning time %.1f ms, max overshoot "
          "%d counts, settled %d/%d\n",
          s.max_error_pct,
          s.max_abs_error_counts,
          s.max_positioning_time_ms,
          s.max_overshoot_counts,
          s.settled_moves,
          s.moves);
    }
  }
  if (compare) {
    std::cout << "\n" << FormatComparison(nodes, summaries);
  }
  return {};
}

int Main(int argc, char** argv) {
  Options o;
  CLI::App app{"tvsctl: CiA 402 master for tvs-gatewayd and other CANopen drives (EPOS2/EPOS4)"};
  app.set_help_all_flag("--help-all", "Help for every subcommand");
  app.require_subcommand(1);
  app.add_option("--can", o.can, "CAN interface, e.g. can0 or vcan0")->required();
  app.add_option("--timeout-ms", o.timeout_ms, "SDO answer timeout per request")
      ->check(CLI::Range(1, 600000));
  app.add_option("--wait-ms", o.wait_ms, "How long enable/move/home/... wait for the drive")
      ->check(CLI::Range(1, 3600000));
  app.add_flag("--json", o.json, "Machine-readable output (one JSON value per line)");
  app.add_option("--eds", o.eds_file, "EDS for object names (default: tvs-gatewayd's own)")
      ->check(CLI::ExistingFile);

  int listen_ms = 1000;
  bool no_probe = false;
  auto* scan = app.add_subcommand(
      "scan", "List nodes: heartbeats/boot-ups and a 0x1000 probe of ids 1..127");
  scan->add_option("--listen-ms", listen_ms, "How long to listen (at least --timeout-ms)");
  scan->add_flag("--no-probe", no_probe, "Only listen, send nothing");

  std::string nmt_cmd, node;
  auto* nmt = app.add_subcommand("nmt", "Send an NMT command");
  nmt->add_option("COMMAND", nmt_cmd, "start | stop | preop | reset | reset-comm")
      ->required()
      ->check(CLI::IsMember({"start", "stop", "preop", "reset", "reset-comm"}));
  nmt->add_option("NODE", node, "node id 1..127 or 'all'")->required();

  std::string object, value, type;
  const auto types = CLI::IsMember({"u8", "u16", "u32", "i8", "i16", "i32", "str", "hex"});
  auto* sdo = app.add_subcommand("sdo", "Read or write an object by SDO");
  sdo->require_subcommand(1);
  auto* sdo_read = sdo->add_subcommand("read", "Read INDEX:SUB (hex) or an EDS name");
  sdo_read->add_option("NODE", node, "node id")->required();
  sdo_read->add_option("OBJECT", object, "INDEX:SUB, e.g. 1008:0, or a name from the EDS")
      ->required();
  sdo_read->add_option("--type", type, "u8|u16|u32|i8|i16|i32|str|hex (default: from the EDS)")
      ->check(types);
  bool block = false;
  sdo_read->add_flag("--block", block, "Use an SDO block upload (with CRC)");
  auto* sdo_write = sdo->add_subcommand("write", "Write VALUE to INDEX:SUB or an EDS name");
  sdo_write->add_option("NODE", node, "node id")->required();
  sdo_write->add_option("OBJECT", object, "INDEX:SUB or a name from the EDS")->required();
  sdo_write->add_option("VALUE", value, "decimal, 0x-hex, text (str) or bytes (hex)")->required();
  sdo_write->add_option("--type", type, "u8|u16|u32|i8|i16|i32|str|hex (default: from the EDS)")
      ->check(types);
  sdo_write->add_flag("--block", block, "Use an SDO block download (with CRC)");

  auto* pdo = app.add_subcommand("pdo", "Show or map PDOs");
  pdo->require_subcommand(1);
  auto* pdo_show = pdo->add_subcommand("show", "Read 0x1400-0x1A03 and decode the mappings");
  pdo_show->add_option("NODE", node, "node id")->required();
  std::string pdo_kind;
  int pdo_n = 1;
  int transmission = -1;
  std::vector<std::string> pdo_objects;
  auto* pdo_map =
      pdo->add_subcommand("map", "Map objects: invalidate, sub0=0, entries, sub0=n, validate");
  pdo_map->add_option("NODE", node, "node id")->required();
  pdo_map->add_option("KIND", pdo_kind, "tpdo | rpdo")
      ->required()
      ->check(CLI::IsMember({"tpdo", "rpdo"}));
  pdo_map->add_option("N", pdo_n, "PDO number 1..4")->required()->check(CLI::Range(1, 4));
  pdo_map->add_option("OBJ", pdo_objects, "INDEX:SUB[/BITS] or NAME[/BITS], up to 8")->required();
  pdo_map->add_option("--transmission", transmission, "transmission type to set (0..255)")
      ->check(CLI::Range(0, 255));

  auto* status =
      app.add_subcommand("status", "Decoded statusword, mode, position, following error, EMCY");
  status->add_option("NODE", node, "node id")->required();
  auto* enable = app.add_subcommand("enable", "Drive the power state machine to Operation enabled");
  enable->add_option("NODE", node, "node id")->required();
  auto* disable =
      app.add_subcommand("disable", "Drive the power state machine to Switch on disabled");
  disable->add_option("NODE", node, "node id")->required();
  auto* fault_reset = app.add_subcommand("fault-reset", "Controlword 0x0000 then 0x0080");
  fault_reset->add_option("NODE", node, "node id")->required();

  int32_t position = 0;
  bool relative = false;
  std::optional<uint32_t> velocity, accel;
  auto* move = app.add_subcommand("move", "Profile position move; waits for target reached");
  move->add_option("NODE", node, "node id")->required();
  move->add_option("POS", position, "target position in increments")->required();
  move->add_flag("--relative", relative, "POS is relative to the current target");
  move->add_option("--velocity", velocity, "profile velocity 0x6081 in rpm");
  move->add_option("--accel", accel, "profile acceleration/deceleration 0x6083/0x6084 in rpm/s");

  int32_t rpm = 0;
  auto* jog = app.add_subcommand("jog", "Profile velocity: run at RPM (0 stops)");
  jog->add_option("NODE", node, "node id")->required();
  jog->add_option("RPM", rpm, "target velocity 0x60FF in rpm")->required();

  int method = 35;
  auto* home = app.add_subcommand("home", "Homing mode; waits for homing attained");
  home->add_option("NODE", node, "node id")->required();
  home->add_option("--method", method, "homing method 0x6098 (35 = actual position; EPOS4: 37)")
      ->check(CLI::Range(-128, 127));

  std::vector<std::string> monitor_nodes;
  std::string csv;
  int period_ms = 200, count = 0;
  auto* monitor =
      app.add_subcommand("monitor", "Live view: state, target vs actual, following error");
  monitor->add_option("NODE", monitor_nodes, "node ids")->required();
  monitor->add_option("--csv", csv, "also write every sample to FILE");
  monitor->add_option("--period-ms", period_ms, "time between samples")
      ->check(CLI::Range(0, 60000));
  monitor->add_option("--count", count, "stop after N samples (0 = until Ctrl-C)");
  bool monitor_tpdo = false;
  monitor->add_flag("--tpdo", monitor_tpdo, "Decode the nodes' TPDOs instead of polling by SDO");

  std::optional<int64_t> kp, ki, kd;
  auto* gains = app.add_subcommand("gains", "Read (and with --kp/--ki/--kd write) position gains");
  gains->add_option("NODE", node, "node id")->required();
  gains->add_option("--kp", kp, "proportional gain");
  gains->add_option("--ki", ki, "integral gain");
  gains->add_option("--kd", kd, "derivative gain");

  std::vector<std::string> exp_nodes;
  std::string moves_text = "1,5,15,90,360";
  ExperimentOptions eo;
  auto add_experiment_options = [&](CLI::App* c) {
    c->add_option("--moves", moves_text, "move sizes in degrees, comma-separated");
    c->add_option("--runs", eo.runs, "runs of each move")->check(CLI::Range(1, 1000));
    c->add_option("--counts-per-rev", eo.counts_per_rev, "encoder counts per revolution")
        ->check(CLI::Range(1u, 1u << 30));
    c->add_option(
        "--velocity", eo.velocity_rpm, "profile velocity 0x6081 in rpm (default: the drive's)");
    c->add_option(
        "--accel",
        eo.acceleration_rpm_s,
        "profile acceleration/deceleration 0x6083/0x6084 in rpm/s (default: the drive's)");
    c->add_option("--sample-ms", eo.sample_ms, "TPDO event timer / SDO poll period")
        ->check(CLI::Range(1, 1000));
    c->add_flag("--sdo-poll", eo.sdo_poll, "Sample by SDO polling even if a TPDO can be mapped");
    c->add_option("--csv", eo.csv_file, "write every sample: node,target_deg,run,time_ms,counts");
    c->add_option("--plot", eo.plot_file, "write an SVG plot of all responses");
  };
  auto* experiment = app.add_subcommand(
      "experiment", "The paper's positioning experiment (profile position) on one drive");
  experiment->add_option("--node", exp_nodes, "node id")->required()->expected(1);
  add_experiment_options(experiment);
  auto* compare =
      app.add_subcommand("compare", "The experiment on two drives, summaries side by side");
  compare->add_option("--node", exp_nodes, "node id (twice: --node A --node B)")
      ->required()
      ->expected(1, 8);
  add_experiment_options(compare);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  std::signal(SIGINT, OnSigint);
  Tool tool(o);
  Result<void, Exit> r;
  if (scan->parsed()) {
    r = CmdScan(tool, listen_ms, !no_probe);
  } else if (nmt->parsed()) {
    r = CmdNmt(tool, nmt_cmd, node);
  } else if (sdo_read->parsed()) {
    r = CmdSdoRead(tool, node, object, type, block);
  } else if (sdo_write->parsed()) {
    r = CmdSdoWrite(tool, node, object, value, type, block);
  } else if (pdo_show->parsed()) {
    r = CmdPdoShow(tool, node);
  } else if (pdo_map->parsed()) {
    r = CmdPdoMap(tool, node, pdo_kind, pdo_n, pdo_objects, transmission);
  } else if (status->parsed()) {
    r = CmdStatus(tool, node);
  } else if (monitor->parsed()) {
    r = CmdMonitor(tool, monitor_nodes, csv, period_ms, count, monitor_tpdo);
  } else if (gains->parsed()) {
    r = CmdGains(tool, node, kp, ki, kd);
  } else if (experiment->parsed() || compare->parsed()) {
    r = CmdExperiment(tool, exp_nodes, moves_text, eo, compare->parsed());
  } else {
    auto parsed = ParseNode(node, false);
    if (!parsed.has_value()) {
      r = Unexpected(parsed.error());
    } else {
      std::unique_ptr<Procedure> p;
      if (enable->parsed()) {
        p = std::make_unique<EnableProcedure>(Cia402State::kOperationEnabled, tool.wait());
      } else if (disable->parsed()) {
        p = std::make_unique<EnableProcedure>(Cia402State::kSwitchOnDisabled, tool.wait());
      } else if (fault_reset->parsed()) {
        p = std::make_unique<FaultResetProcedure>(tool.wait());
      } else if (move->parsed()) {
        p = std::make_unique<MoveProcedure>(MoveParams{.target = position,
                                                       .relative = relative,
                                                       .velocity_rpm = velocity,
                                                       .acceleration_rpm_s = accel,
                                                       .timeout = tool.wait()});
      } else if (jog->parsed()) {
        p = std::make_unique<JogProcedure>(rpm, tool.wait());
      } else {
        p = std::make_unique<HomeProcedure>(static_cast<int8_t>(method), tool.wait());
      }
      r = RunOn(tool, parsed.value(), *p);
    }
  }
  if (!r.has_value() && g_interrupted) {  // monitor ends on Ctrl-C with exit 0
    std::cerr << "tvsctl: interrupted\n";
    return 130;
  }
  if (!r.has_value()) {
    std::cerr << "tvsctl: " << r.error().message << "\n";
    return r.error().code;
  }
  return 0;
}

}  // namespace
}  // namespace tvs::tvsctl

int main(int argc, char** argv) { return tvs::tvsctl::Main(argc, argv); }
