// boot-bench: how long the node takes over the boot a CiA 302 master (lely-core, the stack
// under ros2_canopen) runs on it (issue #13 item 3, docs/benchmarks.md "Boot"). ros2_canopen
// humble gives the whole boot 20 ms by default (boot_timeout_ms), master 1 s.
//
// The conversation, for node 7, in the order lely puts it on the wire after its NMT
// reset-communication to all and our boot-up (a ros2_canopen bus.yml with master heartbeat
// 1000 ms, node heartbeat 500 ms, RPDO1 = 0x6040 + 0x6060, RPDO2 = 0x607A + 0x60FF,
// TPDO1 = 0x6041 + 0x6061, TPDO2 = 0x6064 + 0x606C on every SYNC, two `sdo:` writes):
// the identity reads 0x1000, 0x1018:2, 0x1018:3; the concise DCF (0x1016:1, 0x1017, then per
// PDO: COB-ID invalid, mapping count 0, the entries, the count, COB-ID valid; 0x6081,
// 0x6083); after the node's next heartbeat NMT start. Each request goes out as soon as the
// previous answer is in, so the master's own time is not in the figures.
//
//   boot-bench host [--runs N]
//     In one process, no SocketCAN: the Node from CreateGatewayNode and the Drive over the
//     in-process simulated axis (tvs-gatewayd --backend sim), fed frame by frame the way
//     Daemon::OnCanEvents feeds them (OnFrame, RunDrive if the frame wrote an application object or
//     was NMT or a heartbeat, the end of the batch: a SYNC's
//     TPDOs, the filter set, the next deadline),
//     with the deadline handler run between frames when due. Per frame: request in -> answer
//     out, and request in -> all of the frame's work done (the node's share: the next
//     request cannot be served before). Figures per boot, over N boots.
//   boot-bench frames [--runs N]
//     The same in-process wiring after that boot, operational: SDO upload 0x1000 and SYNC ->
//     TPDO1 + TPDO2, alternating, each split into Node::OnFrame, the RunDrive after it and the
//     rest (filter set, deadline): what every frame costs the daemon beyond the kernel.
//   boot-bench vcan [--runs N] [--iface IF]
//     Where vcan exists (tools/vcan-vm -- build-release/bin/boot-bench vcan): the real
//     tvs-gatewayd --backend sim --node-id 7 and can-echo (node 6, the kernel path alone),
//     the same frames to each, alternating per boot so that load drift hits both alike.
//     NMT reset-node / reset-communication -> boot-up, and the whole conversation, each beside
//     the echo's round trips for as many frames. The first boot also waits, as lely does, for
//     the node's first heartbeat after the last SDO answer (set by 0x1017, the master's
//     configuration, not by the node's speed).
#include <signal.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gateway/config.h"
#include "gateway/drive/drive.h"
#include "gateway/drive/sim_axis_backend.h"
#include "gateway/od_export.h"
#include "gateway/socketcan_bus.h"
#include "protocol/can_frame.h"
#include "protocol/canopen/node.h"
#include "tests/support/subprocess.h"

namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;
using tvs::protocol::CanFrame;

constexpr int kNode = 7;
constexpr int kEchoNode = 6;

[[noreturn]] void Die(const std::string& what) {
  std::fprintf(stderr, "boot-bench: %s\n", what.c_str());
  std::exit(1);
}

CanFrame Frame(const std::string& text) {
  auto f = tvs::protocol::ParseCanFrame(text);
  if (!f)
    Die("bad frame " + text);
  return f.value();
}

double Us(Clock::duration d) { return std::chrono::duration<double, std::micro>(d).count(); }

double ThreadCpuUs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) / 1e3;
}

// One request of the master and what the node must answer. `reply` empty: a download,
// answered 60 + the request's index and sub-index.
struct Step {
  const char* request;  // data of 0x600 + id (SDO) or, with `nmt`, of 0x000
  const char* reply;    // expected data on 0x580 + id, or nullptr for a download's 60 answer
};

// The identity reads and the concise DCF, for node 7 (the requests' data bytes).
constexpr Step kSdoSteps[] = {
    {"4000100000000000", "4300100092010200"},  // 0x1000 device type
    {"4018100200000000", "4318100229060000"},  // 0x1018:2 product code
    {"4018100300000000", "4318100300000100"},  // 0x1018:3 revision
    {"23161001B80B0100", nullptr},             // 0x1016:1 = node 1, 3000 ms
    {"2B171000F4010000", nullptr},             // 0x1017 = 500 ms
    {"2300140107020080", nullptr},             // RPDO1 COB-ID 0x207, invalid
    {"2F00160000000000", nullptr},             // RPDO1 mapping: count 0
    {"2300160110004060", nullptr},             //   0x6040 (16 bit)
    {"2300160208006060", nullptr},             //   0x6060 (8 bit)
    {"2F00160002000000", nullptr},             //   count 2
    {"2300140107020000", nullptr},             // RPDO1 valid
    {"2301140107030080", nullptr},             // RPDO2 COB-ID 0x307, invalid
    {"2F01160000000000", nullptr},             // RPDO2 mapping: count 0
    {"2301160120007A60", nullptr},             //   0x607A (32 bit)
    {"230116022000FF60", nullptr},             //   0x60FF (32 bit)
    {"2F01160002000000", nullptr},             //   count 2
    {"2301140107030000", nullptr},             // RPDO2 valid
    {"2300180187010080", nullptr},             // TPDO1 COB-ID 0x187, invalid
    {"2F00180201000000", nullptr},             // TPDO1 transmission type 1 (every SYNC)
    {"2F001A0000000000", nullptr},             // TPDO1 mapping: count 0
    {"23001A0110004160", nullptr},             //   0x6041 (16 bit)
    {"23001A0208006160", nullptr},             //   0x6061 (8 bit)
    {"2F001A0002000000", nullptr},             //   count 2
    {"2300180187010000", nullptr},             // TPDO1 valid
    {"2301180187020080", nullptr},             // TPDO2 COB-ID 0x287, invalid
    {"2F01180201000000", nullptr},             // TPDO2 transmission type 1
    {"2F011A0000000000", nullptr},             // TPDO2 mapping: count 0
    {"23011A0120006460", nullptr},             //   0x6064 (32 bit)
    {"23011A0220006C60", nullptr},             //   0x606C (32 bit)
    {"2F011A0002000000", nullptr},             //   count 2
    {"2301180187020000", nullptr},             // TPDO2 valid
    {"23816000E8030000", nullptr},             // 0x6081 profile velocity 1000
    {"23836000D0070000", nullptr},             // 0x6083 profile acceleration 2000
};
constexpr int kSdoCount = static_cast<int>(std::size(kSdoSteps));

std::string Hex(const CanFrame& f) {
  std::string s;
  char b[3];
  for (int i = 0; i < f.len; ++i) {
    std::snprintf(b, sizeof b, "%02X", f.data[i]);
    s += b;
  }
  return s;
}

// The answer a step expects (all 8 bytes).
std::string ExpectedReply(const Step& s) {
  if (s.reply != nullptr)
    return s.reply;
  return std::string("60") + std::string(s.request + 2, 6) + "00000000";
}

CanFrame SdoRequest(int node, const Step& s) {
  char id[8];
  std::snprintf(id, sizeof id, "%03X#", 0x600 + node);
  return Frame(std::string(id) + s.request);
}

struct Summary {
  double p50 = 0, p90 = 0, max = 0;
};
Summary Summarise(std::vector<double> v) {
  Summary s;
  if (v.empty())
    return s;
  std::sort(v.begin(), v.end());
  s.p50 = v[v.size() / 2];
  s.p90 = v[std::min(v.size() - 1, v.size() * 9 / 10)];
  s.max = v.back();
  return s;
}

// ---- host: in-process ---------------------------------------------------------------------

using namespace tvs::gateway;
using tvs::protocol::canopen::Node;

// The daemon's cores for one axis with --backend sim, wired as Daemon does it, the CAN socket
// replaced by a capture of what the node sends.
class InProcessGateway {
 public:
  InProcessGateway() {
    const auto now = Clock::now();
    sim_ = std::make_unique<SimAxisBackend>(SimAxisBackend::Params{}, now);
    GatewayConfig config;
    config.node_id = kNode;
    config.heartbeat_ms = 1000;
    config.backend = "sim";
    tvs::protocol::canopen::NodeCallbacks cb;
    cb.send = [this](const CanFrame& f) {
      if (!answered_ && f.id == expect_id_) {
        answered_ = Clock::now();
        answer_ = f;
      }
    };
    cb.on_nmt = [this](tvs::protocol::canopen::NmtState from,
                       tvs::protocol::canopen::NmtState to,
                       tvs::protocol::canopen::NmtReset reset) {
      if (drive_)
        drive_->OnNmt(from, to, reset);
      RefreshFilters();
    };
    cb.on_heartbeat = [this](const tvs::protocol::canopen::HeartbeatEvent& ev) {
      if (drive_)
        drive_->OnHeartbeat(ev);
    };
    auto node = CreateGatewayNode(config, std::move(cb));
    if (!node)
      Die("object dictionary could not be built");
    node_ = std::move(node).value();
    auto drive = Drive::Create(DriveConfig{}, *sim_);
    if (!drive)
      Die("Drive::Create failed");
    drive_ = std::move(drive).value();
    node_->Start(now);
    drive_->Attach(*node_, now);
    RefreshFilters();
  }

  struct Timing {
    double answer_us = 0;     // request in -> answer handed to the bus
    double on_frame_us = 0;   // request in -> Node::OnFrame returned
    double run_drive_us = 0;  // the RunDrive after it (simulated axis, Drive::Tick)
    double done_us = 0;       // request in -> the frame's work done (the loop is free again)
  };

  // One master frame through Daemon::OnCanEvents' path; the answer must be `expect` on
  // `expect_id` (data as hex; empty: any data).
  Timing Handle(const CanFrame& request, uint32_t expect_id, const std::string& expect) {
    RunDueDeadline();
    expect_id_ = expect_id;
    answered_.reset();
    const auto t0 = Clock::now();
    const uint64_t writes = node_->od().application_write_count();
    node_->OnFrame(request, t0);
    const auto t_frame = Clock::now();
    // As the daemon: the drive runs after a frame that wrote an application object (0x2000
    // and up), an NMT command or a heartbeat; otherwise at its own deadline.
    if (node_->od().application_write_count() != writes || request.id == 0x000 ||
        (request.id & 0x780u) == 0x700u)
      RunDrive(t0);
    const auto t_drive = Clock::now();
    node_->FlushSyncTpdos(t_drive);  // the end of the receive batch (a SYNC's TPDOs)
    RefreshFilters();
    (void)NextDeadline();
    const auto t1 = Clock::now();
    if (!answered_)
      Die("no answer on " + std::to_string(expect_id) + " to " + tvs::protocol::ToString(request));
    if (!expect.empty() && Hex(answer_) != expect) {
      Die("answer " + tvs::protocol::ToString(answer_) + " to " + tvs::protocol::ToString(request) +
          ", expected " + expect);
    }
    return {Us(*answered_ - t0), Us(t_frame - t0), Us(t_drive - t_frame), Us(t1 - t0)};
  }

  // Daemon::OnDeadline when its deadline has come (between frames, untimed).
  void RunDueDeadline() {
    const auto now = Clock::now();
    if (NextDeadline() > now)
      return;
    RunDrive(now);
    node_->Tick(now);
  }
  void IdleFor(Clock::duration d) {
    const auto end = Clock::now() + d;
    while (Clock::now() < end)
      RunDueDeadline();
  }

 private:
  void RunDrive(Clock::time_point now) {
    sim_->AdvanceTo(now);
    drive_->Tick(now);
  }
  // Daemon::RefreshFilters' input: the COB-IDs the node receives now.
  void RefreshFilters() { filter_ids_ = node_->ReceiveCanIds(); }
  Clock::time_point NextDeadline() const {
    return std::min({node_->NextDeadline(), drive_->NextDeadline(), sim_->NextDeadline()});
  }

  std::unique_ptr<SimAxisBackend> sim_;
  std::unique_ptr<Node> node_;
  std::unique_ptr<Drive> drive_;
  std::vector<uint32_t> filter_ids_;
  uint32_t expect_id_ = 0;
  std::optional<Clock::time_point> answered_;
  CanFrame answer_;
};

void PrintRow(const char* what,
              const std::vector<double>& answer,
              const std::vector<double>& done) {
  const Summary a = Summarise(answer), d = Summarise(done);
  std::printf("| %s | %.1f / %.1f / %.1f us | %.1f / %.1f / %.1f us |\n",
              what,
              a.p50,
              a.p90,
              a.max,
              d.p50,
              d.p90,
              d.max);
}

int Host(int runs) {
  InProcessGateway gw;
  gw.IdleFor(milliseconds(50));  // the simulated chip's power-up reads
  const uint32_t bootup_id = 0x700 + kNode, sdo_id = 0x580 + kNode;
  std::vector<double> reset_node_a, reset_node_d, reset_comm_all_a, reset_comm_all_d, reset_comm_a,
      reset_comm_d, start_a, start_d, conv_a, conv_d, conv_cpu, sdo_a, sdo_d;
  for (int run = 0; run < runs + 5; ++run) {
    const bool keep = run >= 5;  // warm-up
    auto t = gw.Handle(Frame("000#8107"), bootup_id, "00");
    if (keep) {
      reset_node_a.push_back(t.answer_us);
      reset_node_d.push_back(t.done_us);
    }
    gw.IdleFor(milliseconds(5));
    t = gw.Handle(Frame("000#8207"), bootup_id, "00");
    if (keep) {
      reset_comm_a.push_back(t.answer_us);
      reset_comm_d.push_back(t.done_us);
    }
    gw.IdleFor(milliseconds(2));
    // lely: reset communication to all, then the boot conversation.
    const double cpu0 = ThreadCpuUs();
    t = gw.Handle(Frame("000#8200"), bootup_id, "00");
    double sum_a = t.answer_us, sum_d = t.done_us;
    if (keep) {
      reset_comm_all_a.push_back(t.answer_us);
      reset_comm_all_d.push_back(t.done_us);
    }
    for (const Step& s : kSdoSteps) {
      t = gw.Handle(SdoRequest(kNode, s), sdo_id, ExpectedReply(s));
      sum_a += t.answer_us;
      sum_d += t.done_us;
      if (keep) {
        sdo_a.push_back(t.answer_us);
        sdo_d.push_back(t.done_us);
      }
    }
    // NMT start: the node's answer is its heartbeat with the new state.
    t = gw.Handle(Frame("000#0107"), bootup_id, "05");
    sum_a += t.answer_us;
    sum_d += t.done_us;
    if (keep) {
      start_a.push_back(t.answer_us);
      start_d.push_back(t.done_us);
      conv_a.push_back(sum_a);
      conv_d.push_back(sum_d);
      conv_cpu.push_back(ThreadCpuUs() - cpu0);
    }
    gw.IdleFor(milliseconds(2));
  }
  std::printf(
      "boot-bench host: node %d, in-process Node + Drive (--backend sim), %d boots\n", kNode, runs);
  std::printf("| p50 / p90 / max | request -> answer | request -> work done |\n|---|---|---|\n");
  PrintRow("NMT reset node (000#8107) -> boot-up", reset_node_a, reset_node_d);
  PrintRow("NMT reset communication (000#8207) -> boot-up", reset_comm_a, reset_comm_d);
  PrintRow("NMT reset communication all (000#8200) -> boot-up", reset_comm_all_a, reset_comm_all_d);
  PrintRow("one SDO of the conversation", sdo_a, sdo_d);
  PrintRow("NMT start (000#0107) -> heartbeat 05", start_a, start_d);
  char what[96];
  std::snprintf(what, sizeof what, "whole boot: reset all + %d SDOs + start (sum)", kSdoCount);
  PrintRow(what, conv_a, conv_d);
  const Summary cpu = Summarise(conv_cpu);
  std::printf(
      "whole boot, this thread's CPU time (what preemption by other processes does not "
      "inflate): p50 %.1f us, p90 %.1f us, max %.1f us\n",
      cpu.p50,
      cpu.p90,
      cpu.max);
  std::vector<double> sorted = conv_d;
  std::sort(sorted.begin(), sorted.end());
  const double p99 = sorted[std::min(sorted.size() - 1, sorted.size() * 99 / 100)];
  const long over =
      std::count_if(sorted.begin(), sorted.end(), [](double us) { return us > 5000; });
  std::printf(
      "node's share of the boot: p50 %.3f ms, p99 %.3f ms, max %.3f ms; %ld of %d boots "
      "over the 5 ms target\n",
      sorted[sorted.size() / 2] / 1000,
      p99 / 1000,
      sorted.back() / 1000,
      over,
      runs);
  return 0;
}

// Per-frame costs after the boot, node operational: an SDO upload of 0x1000 and a SYNC
// (TPDO1 and TPDO2 on every SYNC, as the conversation mapped them), alternating.
int Frames(int runs) {
  InProcessGateway gw;
  gw.IdleFor(milliseconds(50));
  const uint32_t bootup_id = 0x700 + kNode, sdo_id = 0x580 + kNode;
  gw.Handle(Frame("000#8200"), bootup_id, "00");
  for (const Step& s : kSdoSteps)
    gw.Handle(SdoRequest(kNode, s), sdo_id, ExpectedReply(s));
  gw.Handle(Frame("000#0107"), bootup_id, "05");
  gw.IdleFor(milliseconds(20));
  struct Rows {
    std::vector<double> answer, on_frame, run_drive, done;
    void Add(const InProcessGateway::Timing& t) {
      answer.push_back(t.answer_us);
      on_frame.push_back(t.on_frame_us);
      run_drive.push_back(t.run_drive_us);
      done.push_back(t.done_us);
    }
  } sdo, sync;
  const CanFrame upload = SdoRequest(kNode, kSdoSteps[0]);
  const CanFrame sync_frame = Frame("080#");
  for (int i = 0; i < runs + 100; ++i) {
    auto a = gw.Handle(upload, sdo_id, kSdoSteps[0].reply);
    gw.IdleFor(std::chrono::microseconds(200));
    auto b = gw.Handle(sync_frame, 0x180u + kNode, "");
    gw.IdleFor(std::chrono::microseconds(200));
    if (i < 100)
      continue;  // warm-up
    sdo.Add(a);
    sync.Add(b);
  }
  std::printf(
      "boot-bench frames: node %d operational, in-process Node + Drive (--backend sim), "
      "%d of each, p50 / p90 in us\n",
      kNode,
      runs);
  std::printf(
      "| frame | request -> answer | Node::OnFrame | RunDrive after it | all work done |\n");
  std::printf("|---|---|---|---|---|\n");
  auto row = [](const char* what, const Rows& r) {
    const Summary a = Summarise(r.answer), f = Summarise(r.on_frame), d = Summarise(r.run_drive),
                  t = Summarise(r.done);
    std::printf("| %s | %.2f / %.2f | %.2f / %.2f | %.2f / %.2f | %.2f / %.2f |\n",
                what,
                a.p50,
                a.p90,
                f.p50,
                f.p90,
                d.p50,
                d.p90,
                t.p50,
                t.p90);
  };
  row("SDO upload 0x1000", sdo);
  row("SYNC -> TPDO1 + TPDO2", sync);
  return 0;
}

// ---- vcan: the real daemon -------------------------------------------------------------

std::string g_bin;
std::string g_iface = "vcan0";

std::unique_ptr<SocketCanBus> OpenBus() {
  SocketCanBus::Options o;
  o.receive_errors = false;
  auto bus = SocketCanBus::Open(g_iface, o);
  if (!bus)
    Die(bus.error().Describe());
  auto b = std::move(bus).value();
  const CanFilter f[] = {{0x580u + kNode, 0x7FF, false},
                         {0x700u + kNode, 0x7FF, false},
                         {0x580u + kEchoNode, 0x7FF, false}};
  (void)b->SetFilters(f);
  return b;
}

// The next frame on `id` (data checked against `expect` unless empty); its arrival time.
Clock::time_point Await(SocketCanBus& bus,
                        uint32_t id,
                        const std::string& expect,
                        const CanFrame& request,
                        milliseconds timeout = milliseconds(3000)) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    auto f = bus.ReceiveFrameUntil(deadline);
    if (!f)
      Die(f.error().Describe());
    if (!f.value())
      Die("no answer on " + std::to_string(id) + " to " + tvs::protocol::ToString(request));
    const auto at = Clock::now();
    if (f.value()->frame.id != id)
      continue;
    // On 0x700 + id a periodic heartbeat may come before the frame awaited: skip it.
    if ((id & 0x780u) == 0x700u && !expect.empty() && Hex(f.value()->frame) != expect)
      continue;
    if (!expect.empty() && Hex(f.value()->frame) != expect) {
      Die("answer " + tvs::protocol::ToString(f.value()->frame) + " to " +
          tvs::protocol::ToString(request) + ", expected " + expect);
    }
    return at;
  }
}

double RoundTrip(SocketCanBus& bus,
                 const CanFrame& request,
                 uint32_t id,
                 const std::string& expect) {
  const auto t0 = Clock::now();
  bus.Send(request);
  return Us(Await(bus, id, expect, request) - t0);
}

// One echo round trip (606# -> 586#) with the request's data.
double Echo(SocketCanBus& bus, const char* data) {
  char text[32];
  std::snprintf(text, sizeof text, "%03X#%s", 0x600 + kEchoNode, data);
  return RoundTrip(bus, Frame(text), 0x580u + kEchoNode, "");
}

void PrintVs(const char* what, const std::vector<double>& ours, const std::vector<double>& echo) {
  const Summary o = Summarise(ours), e = Summarise(echo);
  std::printf("| %s | %.0f / %.0f / %.0f us | %.0f / %.0f / %.0f us | %.2f |\n",
              what,
              o.p50,
              o.p90,
              o.max,
              e.p50,
              e.p90,
              e.max,
              o.p50 / e.p50);
}

int Vcan(int runs) {
  auto bus = OpenBus();
  tvs::testsupport::Subprocess echo({g_bin + "/can-echo", g_iface, std::to_string(kEchoNode)});
  tvs::testsupport::Subprocess gw({g_bin + "/tvs-gatewayd",
                                   "--can",
                                   g_iface,
                                   "--node-id",
                                   std::to_string(kNode),
                                   "--heartbeat-ms",
                                   "1000",
                                   "--backend",
                                   "sim"},
                                  /*merge_stderr=*/true);
  const uint32_t bootup_id = 0x700u + kNode, sdo_id = 0x580u + kNode;
  Await(*bus, bootup_id, "00", Frame("000#"), milliseconds(60000));
  std::vector<double> reset_node, reset_comm, reset_all, conv, start, echo_one, echo_conv;
  double heartbeat_wait_ms = -1;
  for (int run = 0; run < runs + 3; ++run) {
    const bool keep = run >= 3;  // warm-up
    const double rn = RoundTrip(*bus, Frame("000#8107"), bootup_id, "00");
    const double e1 = Echo(*bus, "4000100000000000");
    const double rc = RoundTrip(*bus, Frame("000#8207"), bootup_id, "00");
    const double e2 = Echo(*bus, "4000100000000000");
    // The boot as lely runs it: reset all, identity, concise DCF, (heartbeat), start.
    const auto c0 = Clock::now();
    const double ra = RoundTrip(*bus, Frame("000#8200"), bootup_id, "00");
    for (const Step& s : kSdoSteps)
      RoundTrip(*bus, SdoRequest(kNode, s), sdo_id, ExpectedReply(s));
    const auto last_answer = Clock::now();
    if (run == 0) {
      // lely listens for the heartbeat only once the configuration is done.
      const auto hb = Await(*bus, bootup_id, "7F", Frame("000#"), milliseconds(3000));
      heartbeat_wait_ms = std::chrono::duration<double, std::milli>(hb - last_answer).count();
    }
    const auto s0 = Clock::now();
    bus->Send(Frame("000#0107"));
    const auto s1 = Await(*bus, bootup_id, "05", Frame("000#0107"));
    const double conversation = Us(last_answer - c0) + Us(s1 - s0);
    // The same number of frames through the echo, back to back.
    double echo_sum = 0;
    echo_sum += Echo(*bus, "4000100000000000");  // for the reset's boot-up
    for (const Step& s : kSdoSteps)
      echo_sum += Echo(*bus, s.request);
    echo_sum += Echo(*bus, "4000100000000000");  // for the start's heartbeat
    // Drain the daemon's log lines so its pipe never fills.
    while (gw.ReadLine(milliseconds(0))) {
    }
    if (!keep)
      continue;
    reset_node.push_back(rn);
    reset_comm.push_back(rc);
    reset_all.push_back(ra);
    echo_one.push_back(e1);
    echo_one.push_back(e2);
    start.push_back(Us(s1 - s0));
    conv.push_back(conversation);
    echo_conv.push_back(echo_sum);
  }
  gw.Signal(SIGTERM);
  while (gw.ReadLine(milliseconds(5000))) {
  }
  gw.Wait(milliseconds(5000));
  echo.Signal(SIGTERM);
  echo.Wait(milliseconds(5000));
  std::printf(
      "boot-bench vcan: tvs-gatewayd --backend sim --node-id %d on %s, %d boots, each "
      "beside can-echo\n",
      kNode,
      g_iface.c_str(),
      runs);
  std::printf("| p50 / p90 / max | tvs-gatewayd | can-echo, as many frames | ratio p50 |\n");
  std::printf("|---|---|---|---|\n");
  PrintVs("NMT reset node -> boot-up", reset_node, echo_one);
  PrintVs("NMT reset communication -> boot-up", reset_comm, echo_one);
  PrintVs("NMT reset communication all -> boot-up", reset_all, echo_one);
  PrintVs("NMT start -> heartbeat 05", start, echo_one);
  char what[96];
  std::snprintf(what, sizeof what, "whole boot: reset all + %d SDOs + start", kSdoCount);
  PrintVs(what, conv, echo_conv);
  std::printf(
      "first heartbeat after the last SDO answer (0x1017 = 500 ms, written %d answers "
      "earlier): %.1f ms\n",
      kSdoCount - 5,
      heartbeat_wait_ms);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  g_bin = std::string(argv[0]).substr(0, std::string(argv[0]).rfind('/'));
  if (argc < 2) {
    std::fprintf(stderr, "usage: boot-bench host|frames|vcan [--runs N] [--iface IF]\n");
    return 2;
  }
  const std::string mode = argv[1];
  int runs = mode == "host" ? 1000 : 50;
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--runs") {
      runs = std::atoi(argv[i + 1]);
    } else if (a == "--iface") {
      g_iface = argv[i + 1];
    } else {
      std::fprintf(stderr, "boot-bench: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  if (runs < 1)
    runs = 1;
  if (mode == "host")
    return Host(runs);
  if (mode == "vcan")
    return Vcan(runs);
  if (mode == "frames")
    return Frames(runs);
  std::fprintf(stderr, "usage: boot-bench host|frames|vcan [--runs N] [--iface IF]\n");
  return 2;
}
