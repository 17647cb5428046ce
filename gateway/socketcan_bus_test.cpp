// SocketCAN adapter against a real kernel CAN stack (label `vcan`: run through tools/vcan-vm).
#include "gateway/socketcan_bus.h"

#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <thread>

#include "protocol/result_matchers.h"
#include "tests/support/subprocess.h"
#include "tests/support/vcan.h"

namespace tvs::gateway {
namespace {

using protocol::CanFrame;
using protocol::ParseCanFrame;
using protocol::ToString;
using testsupport::Candump;
using testsupport::Cansend;
using testsupport::RunCommand;
using testsupport::Subprocess;
using ::tvs::testing::IsOk;

constexpr char kIface[] = "vcan0";

std::unique_ptr<SocketCanBus> OpenOrFail(const std::string& ifname,
                                         SocketCanBus::Options options = {}) {
  auto bus = SocketCanBus::Open(ifname, options);
  if (!bus.has_value()) {
    ADD_FAILURE() << bus.error().Describe();
    return nullptr;
  }
  return std::move(bus).value();
}

// Waits up to `timeout` for the next data frame (error frames are skipped).
std::optional<ReceivedFrame> NextFrame(SocketCanBus& bus, std::chrono::milliseconds timeout) {
  auto f = bus.ReceiveFrameUntil(std::chrono::steady_clock::now() + timeout);
  if (!f.has_value()) {
    ADD_FAILURE() << f.error().Describe();
    return std::nullopt;
  }
  return f.value();
}

CanFrame FromText(const char* text) {
  auto f = ParseCanFrame(text);
  EXPECT_THAT(f, IsOk()) << text;
  return f.value_or(CanFrame{});
}

TEST(SocketCanBus, MissingInterface_IsEnodev) {
  auto bus = SocketCanBus::Open("nosuchcan0");
  ASSERT_FALSE(bus.has_value());
  EXPECT_EQ(bus.error().err, ENODEV) << bus.error().Describe();
}

TEST(SocketCanBus, DownInterface_IsEnetdown) {
  ASSERT_EQ(RunCommand({"ip", "link", "add", "dev", "tvsdown0", "type", "vcan"}), 0);
  auto bus = SocketCanBus::Open("tvsdown0");
  RunCommand({"ip", "link", "del", "dev", "tvsdown0"});
  ASSERT_FALSE(bus.has_value());
  EXPECT_EQ(bus.error().err, ENETDOWN) << bus.error().Describe();
}

TEST(SocketCanBus, SentFrames_AreSeenByCandumpByteForByte) {
  auto bus = OpenOrFail(kIface);
  ASSERT_TRUE(bus);
  Candump dump(kIface);
  ASSERT_TRUE(dump.ready());
  const char* frames[] = {"123#DEADBEEF",
                          "000#",
                          "7FF#0102030405060708",
                          "12345678#00",
                          "1FFFFFFF#AABB",
                          "701#R",
                          "601#R8"};
  for (const char* text : frames) {
    EXPECT_EQ(bus->Send(FromText(text)), CanTxQueue::SendOutcome::kSent) << text;
  }
  for (const char* text : frames)
    EXPECT_EQ(dump.NextFrame(), text);
}

TEST(SocketCanBus, CansendFrames_ArriveWithTimestamps) {
  auto bus = OpenOrFail(kIface);
  ASSERT_TRUE(bus);
  const char* frames[] = {"181#00112233", "0000ABCD#", "705#R1", "080#"};
  const auto before = std::chrono::system_clock::now().time_since_epoch();
  for (const char* text : frames) {
    ASSERT_EQ(Cansend(kIface, text), 0) << text;
    auto got = NextFrame(*bus, std::chrono::seconds(5));
    ASSERT_TRUE(got) << text;
    EXPECT_EQ(ToString(got->frame), text);
    EXPECT_GE(got->timestamp, before);
    EXPECT_LE(got->timestamp, std::chrono::system_clock::now().time_since_epoch());
  }
}

TEST(SocketCanBus, ReceiveBatch_ReadsWhatIsQueuedInOrder_ShortBatchWhenEmpty) {
  auto rx = OpenOrFail(kIface);
  auto tx = OpenOrFail(kIface);
  ASSERT_TRUE(rx && tx);
  std::array<CanRxEvent, 4> batch;
  auto none = rx->ReceiveBatch(batch);
  ASSERT_THAT(none, IsOk());
  EXPECT_EQ(none.value(), 0u);
  const char* frames[] = {"123#01", "124#0203", "00000125#04", "126#R", "127#05", "128#06"};
  for (const char* text : frames)
    ASSERT_EQ(tx->Send(FromText(text)), CanTxQueue::SendOutcome::kSent) << text;
  // Wait until all six are queued on `rx`, then read them: 4 (a full batch), then 2 (short:
  // the queue is empty), then 0.
  pollfd p{rx->fd(), POLLIN, 0};
  ASSERT_EQ(::poll(&p, 1, 5000), 1);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  std::vector<std::string> got;
  for (size_t expect : {4u, 2u, 0u}) {
    auto n = rx->ReceiveBatch(batch);
    ASSERT_THAT(n, IsOk());
    ASSERT_EQ(n.value(), expect);
    for (size_t i = 0; i < n.value(); ++i) {
      const auto* f = std::get_if<ReceivedFrame>(&batch[i]);
      ASSERT_NE(f, nullptr);
      EXPECT_GT(f->timestamp.count(), 0);
      got.push_back(ToString(f->frame));
    }
  }
  EXPECT_EQ(got, (std::vector<std::string>(std::begin(frames), std::end(frames))));
}

TEST(SocketCanBus, KernelFilters_PassOnlyMatchingIds) {
  auto bus = OpenOrFail(kIface);
  ASSERT_TRUE(bus);
  // An SDO server's view: 0x600 + node id 5, and NMT (0x000); plus one extended id.
  const CanFilter filters[] = {
      {0x605, 0x7FF, false}, {0x000, 0x7FF, false}, {0x1ABC0000, 0x1FFF0000, true}};
  ASSERT_THAT(bus->SetFilters(filters), IsOk());
  for (const char* text :
       {"606#01", "605#02", "00000605#03", "000#0105", "1ABC1234#04", "1ABD0000#05", "585#06"}) {
    ASSERT_EQ(Cansend(kIface, text), 0);
  }
  std::vector<std::string> got;
  while (auto f = NextFrame(*bus, std::chrono::milliseconds(500)))
    got.push_back(ToString(f->frame));
  EXPECT_EQ(got, (std::vector<std::string>{"605#02", "000#0105", "1ABC1234#04"}));

  ASSERT_THAT(bus->AcceptAll(), IsOk());
  ASSERT_EQ(Cansend(kIface, "606#07"), 0);
  auto f = NextFrame(*bus, std::chrono::seconds(5));
  ASSERT_TRUE(f);
  EXPECT_EQ(ToString(f->frame), "606#07");
}

TEST(SocketCanBus, ErrorFrames_AreReported) {
  auto bus = OpenOrFail(kIface);
  ASSERT_TRUE(bus);
  // vcan never raises bus errors by itself: inject a bus-off error frame the way a
  // controller driver would deliver it.
  const int raw = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  ASSERT_GE(raw, 0);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(if_nametoindex(kIface));
  ASSERT_EQ(::bind(raw, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  can_frame err{};
  err.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF | CAN_ERR_CRTL;
  err.len = CAN_ERR_DLC;
  err.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  ASSERT_EQ(::write(raw, &err, sizeof err), static_cast<ssize_t>(sizeof err));
  ::close(raw);

  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  std::optional<CanErrorReport> report;
  while (!report && std::chrono::steady_clock::now() < deadline) {
    auto ev = bus->Receive();
    ASSERT_THAT(ev, IsOk());
    if (!ev.value()) {
      pollfd p{bus->fd(), POLLIN, 0};
      ::poll(&p, 1, 100);
      continue;
    }
    if (auto* e = std::get_if<CanErrorReport>(&*ev.value()))
      report = *e;
  }
  ASSERT_TRUE(report);
  EXPECT_TRUE(report->bus_off());
  EXPECT_EQ(report->Describe(), "controller problem, bus-off (error passive)");
}

TEST(SocketCanBus, InterfaceDown_SendFailsWithEnetdown_ThenRecovers) {
  auto bus = OpenOrFail("vcan1");
  ASSERT_TRUE(bus);
  ASSERT_EQ(RunCommand({"ip", "link", "set", "vcan1", "down"}), 0);
  EXPECT_EQ(bus->Send(FromText("123#01")), CanTxQueue::SendOutcome::kFailed);
  ASSERT_TRUE(bus->last_tx_error());
  EXPECT_EQ(bus->last_tx_error()->err, ENETDOWN) << bus->last_tx_error()->Describe();
  ASSERT_EQ(RunCommand({"ip", "link", "set", "vcan1", "up"}), 0);
  // The kernel reports the down event on the socket once (ENETDOWN on read); after that the
  // same socket works again.
  (void)bus->Receive();
  EXPECT_EQ(bus->Send(FromText("123#02")), CanTxQueue::SendOutcome::kSent);
}

// Reads a counter of `iface` from sysfs (0 if absent).
uint64_t InterfaceCounter(const std::string& iface, const std::string& name) {
  std::ifstream in("/sys/class/net/" + iface + "/statistics/" + name);
  uint64_t v = 0;
  in >> v;
  return v;
}

// 100,000 frames from cangen as fast as the kernel takes them: every frame is received or
// counted as dropped by the kernel, none vanishes unaccounted. The kernel drops in two places
// and counts both: at this socket's receive queue (SO_RXQ_OVFL, per socket) and, before any
// socket, in the per-CPU backlog that vcan's loopback goes through (netdev_max_backlog; the
// interface's rx_dropped counter).
TEST(SocketCanBus, CangenStorm_ReceivedPlusDroppedEqualsSent) {
  constexpr int kFrames = 100000;
  { std::ofstream("/proc/sys/net/core/netdev_max_backlog") << 100000; }
  auto bus = OpenOrFail(kIface);
  ASSERT_TRUE(bus);
  const CanFilter storm[] = {{0x321, 0x7FF, false}};
  ASSERT_THAT(bus->SetFilters(storm), IsOk());
  const uint32_t socket_dropped_before = bus->kernel_dropped();
  const uint64_t backlog_dropped_before = InterfaceCounter(kIface, "rx_dropped");

  Subprocess cangen({"cangen",
                     kIface,
                     "-g",
                     "0",
                     "-n",
                     std::to_string(kFrames),
                     "-I",
                     "321",
                     "-L",
                     "8",
                     "-D",
                     "i"});
  const auto start = std::chrono::steady_clock::now();
  int received = 0;
  bool generator_done = false;
  bool marker_sent = false;
  auto last_frame = std::chrono::steady_clock::now();
  for (;;) {
    auto ev = bus->Receive();
    ASSERT_THAT(ev, IsOk());
    if (ev.value()) {
      if (auto* f = std::get_if<ReceivedFrame>(&*ev.value())) {
        // The kernel reports SO_RXQ_OVFL only with a received frame, so drops after the
        // last queued storm frame show up with the marker, which ends the count.
        if (f->frame.len == 0)
          break;
        ++received;
        last_frame = std::chrono::steady_clock::now();
      }
      continue;
    }
    if (!generator_done)
      generator_done = cangen.Wait(std::chrono::milliseconds(0)).has_value();
    if (generator_done && !marker_sent &&
        std::chrono::steady_clock::now() - last_frame > std::chrono::milliseconds(500)) {
      ASSERT_EQ(Cansend(kIface, "321#"), 0);  // the storm's frames all have 8 bytes
      marker_sent = true;
    }
    pollfd p{bus->fd(), POLLIN, 0};
    ::poll(&p, 1, 100);
  }
  const double seconds = std::chrono::duration<double>(last_frame - start).count();
  ASSERT_EQ(cangen.Wait(std::chrono::seconds(1)), 0);
  const uint64_t socket_dropped = bus->kernel_dropped() - socket_dropped_before;
  const uint64_t backlog_dropped = InterfaceCounter(kIface, "rx_dropped") - backlog_dropped_before;
  std::printf(
      "storm: received %d, dropped at the socket %llu, in the backlog %llu, %.0f frames/s\n",
      received,
      static_cast<unsigned long long>(socket_dropped),
      static_cast<unsigned long long>(backlog_dropped),
      received / seconds);
  EXPECT_EQ(static_cast<uint64_t>(received) + socket_dropped + backlog_dropped,
            static_cast<uint64_t>(kFrames));
}

}  // namespace
}  // namespace tvs::gateway
