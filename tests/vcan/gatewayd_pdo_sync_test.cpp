// tvs-gatewayd --backend sim driven by PDOs only, with SYNC at 1 kHz (issue #6 item 5, label
// `vcan`: run through tools/vcan-vm). TPDO2 (0x6041 + 0x6064, docs/cia402.md "Default PDO
// mapping") is switched to transmission type 1 (every SYNC); RPDO2 (controlword + target)
// carries the whole profile-position handshake.
//
// The SYNC producer is a thread of this test (absolute 1 ms deadlines, SCHED_FIFO where it
// may, 1 ns timer slack; a late wake-up sends the missed SYNCs at once, so the average stays
// 1 kHz), with the 1-byte counter (0x1019 = 240) so a lost SYNC shows as a counter gap. The
// bus is read on a raw socket with an 8 MiB buffer and the kernel's drop counter; the
// daemon's own drops come from its exit counters. Every loss is a failure. The daemon's pace
// (TPDO2 per second, most TPDO2 owed) is printed, not asserted: a Debug daemon in the TCG
// guest falls behind 1 kHz under host load and catches up from its queue (kRunSyncs).
#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "gateway/socketcan_bus.h"
#include "protocol/can_frame.h"
#include "tests/vcan/drive_fixture.h"

namespace tvs::vcantest {
namespace {

using gateway::CanFilter;
using gateway::SocketCanBus;
using protocol::CanFrame;

constexpr uint8_t kCounterOverflow = 240;  // 0x1019: SYNC counter 1..240
constexpr int64_t kPeriodNs = 1'000'000;   // 1 kHz
// SYNCs of the whole run (2.5 s; the move takes ~250 of them). Bounded by the daemon's
// receive queue, so that the run cannot overflow it whatever the daemon's pace: its 4 MiB
// SO_RCVBUFFORCE is charged as 8 MiB and holds ~10,900 CAN frames (measured in the guest: ~768 B
// each; 2,731 with the 1 MiB it had when this bound was chosen), and a Debug tvs-gatewayd answers
// only 340-1000 SYNC/s in the TCG guest under host load (Release: 1 kHz), so the backlog can
// approach the whole run.
constexpr int kRunSyncs = 2500;
// Lowest SYNC rate accepted: the least-squares slope of the SYNCs' kernel receive timestamps
// against their index (the average rate over the run, insensitive to where a guest stall
// falls; first-to-last alone loses 6 % to a 150 ms stall just before the last SYNC). The
// producer sends what it owes on every wake-up: measured 998.2-1001.7 Hz in 11 runs under
// host load (wake-ups up to 160 ms late). A 160 ms stall right at the end of the run would
// still fit 988 Hz; 980 Hz fails a producer that drifts (relative sleeps) or skips deadlines.
constexpr double kMinRateHz = 980.0;

/// SYNCs per second from the least-squares slope of timestamp (ns) against index.
double FittedRateHz(const std::vector<int64_t>& t_ns) {
  const size_t n = t_ns.size();
  if (n < 2)
    return 0.0;
  const double mean_i = static_cast<double>(n - 1) / 2;
  double mean_t = 0;
  for (int64_t t : t_ns)
    mean_t += static_cast<double>(t - t_ns[0]) / static_cast<double>(n);
  double num = 0, den = 0;
  for (size_t i = 0; i < n; ++i) {
    const double di = static_cast<double>(i) - mean_i;
    num += di * (static_cast<double>(t_ns[i] - t_ns[0]) - mean_t);
    den += di * di;
  }
  return num > 0 ? 1e9 * den / num : 0.0;
}

int64_t MonotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

/// A SYNC producer thread: `count` SYNCs `080#<counter>`, one due every kPeriodNs from Start(),
/// at absolute deadlines (clock_nanosleep TIMER_ABSTIME); every due SYNC is sent on wake-up,
/// so a late wake-up sends the missed ones back to back and the average rate is the nominal one.
class SyncProducer {
 public:
  struct Stats {
    int64_t sent = 0;
    int late_wakeups = 0;     // wake-ups that found more than one SYNC due
    int64_t max_burst = 0;    // most SYNCs sent by one wake-up
    int64_t max_late_ns = 0;  // largest wake-up delay past the first due SYNC
    bool fifo = false;        // SCHED_FIFO was granted
    std::string error;        // a send failed for good
  };

  void Start(int64_t count) {
    thread_ = std::thread([this, count] { Run(count); });
  }
  /// Waits until all were sent (or stops the producer early with `now`); returns its stats.
  Stats Join(bool now = false) {
    if (now)
      stop_ = true;
    if (thread_.joinable())
      thread_.join();
    return stats_;
  }
  ~SyncProducer() { Join(/*now=*/true); }

 private:
  void Run(int64_t count) {
    // Timer slack 1 ns: the default 50 µs would make every wake-up late by up to that.
    prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
    // Real-time priority where permitted (root in the VM): the producer then runs before the
    // daemon, candump and this test's reader when they compete for the guest's two vCPUs.
    sched_param param{};
    param.sched_priority = 50;
    stats_.fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0;
    SocketCanBus::Options options;
    options.receive_errors = false;
    auto bus = SocketCanBus::Open(kIface, options);
    if (!bus) {
      stats_.error = "open: " + bus.error().Describe();
      return;
    }
    (void)(*bus)->SetFilters({});  // sends only: no receive queue to fill
    CanFrame sync{.id = 0x080, .len = 1};
    const int64_t start = MonotonicNs();
    int64_t due = start;  // of SYNC number stats_.sent
    while (!stop_ && stats_.sent < count) {
      const int64_t now = MonotonicNs();
      if (now >= due)
        stats_.max_late_ns = std::max(stats_.max_late_ns, now - due);
      int64_t burst = 0;
      while (due <= now && stats_.sent < count) {
        sync.data[0] = static_cast<uint8_t>(stats_.sent % kCounterOverflow + 1);
        const auto outcome = (*bus)->Send(sync);
        if (outcome == gateway::CanTxQueue::SendOutcome::kQueueFull ||
            outcome == gateway::CanTxQueue::SendOutcome::kFailed) {
          stats_.error = "send refused";
          return;
        }
        while ((*bus)->tx_pending() && !stop_) {
          if (!(*bus)->FlushTx()) {
            stats_.error = "flush failed";
            return;
          }
        }
        ++stats_.sent;
        ++burst;
        due = start + stats_.sent * kPeriodNs;
      }
      if (burst > 1)
        ++stats_.late_wakeups;
      stats_.max_burst = std::max(stats_.max_burst, burst);
      const timespec at{static_cast<time_t>(due / 1'000'000'000),
                        static_cast<long>(due % 1'000'000'000)};
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &at, nullptr);
    }
  }

  std::thread thread_;
  std::atomic<bool> stop_{false};
  Stats stats_;
};

class PdoSyncTest : public DriveFixture {};

TEST_F(PdoSyncTest, Rpdo2MovesAxis_OneTpdo2PerSyncAt1kHz) {
  StartDaemon();
  // SYNC counter 1..240 (0x1019; writable while 0x1006 is 0, the default).
  Write(0x1019, 0, kCounterOverflow, 1);
  // TPDO2 transmission type 1: synchronous, every SYNC (0x1801:2, allowed while valid).
  EXPECT_EQ(Sdo("2F01180201000000"), "581#6001180200000000");
  EXPECT_EQ(Sdo("4001180200000000"), "581#4F01180201000000");
  Write(0x6060, 0, 1, 1);    // profile position
  Write(0x6081, 0, 300, 4);  // 300 rpm: one turn takes ~0.25 s, ~250 SYNCs of motion
  Write(0x6083, 0, 3000, 4);
  StartOperational();

  // The reader: SYNC, EMCY, TPDO1, TPDO2 only, 8 MiB (SO_RCVBUFFORCE: root in the VM; the
  // kernel doubles the value it keeps), kernel drops counted (SO_RXQ_OVFL).
  SocketCanBus::Options options;
  options.rcvbuf_bytes = 8 << 20;
  options.receive_errors = false;
  auto opened = SocketCanBus::Open(kIface, options);
  ASSERT_TRUE(opened.has_value()) << opened.error().Describe();
  std::unique_ptr<SocketCanBus> bus = std::move(*opened);
  const CanFilter filters[] = {{0x080, 0x7FF}, {0x081, 0x7FF}, {0x181, 0x7FF}, {0x281, 0x7FF}};
  ASSERT_TRUE(bus->SetFilters(filters).has_value());
  int rcvbuf = 0;
  socklen_t rcvbuf_len = sizeof rcvbuf;
  getsockopt(bus->fd(), SOL_SOCKET, SO_RCVBUF, &rcvbuf, &rcvbuf_len);
  // candump is not needed any more: stopping it leaves the guest's CPU to the daemon.
  dump_.reset();

  int64_t syncs = 0, tpdo2 = 0, tpdo2_ahead = 0, counter_gaps = 0, max_outstanding = 0;
  int emcys = 0, frames = 0;
  int expected_counter = 1;
  bool saw_ack = false, saw_reached = false, saw_reached_before_ack = false;
  int64_t first_sync_ns = 0, last_sync_ns = 0, last_tpdo2_ns = 0;
  std::vector<int64_t> sync_ns;
  sync_ns.reserve(kRunSyncs);
  int32_t last_position = INT32_MIN;
  std::string last_tpdo2, first_emcy;
  // Reads frames until `done(frame text)` holds (true) or `timeout` (false); counts everything.
  auto pump_until = [&](auto done, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      auto r = bus->Receive();
      if (!r.has_value()) {
        ADD_FAILURE() << "receive: " << r.error().Describe();
        return false;
      }
      if (!r->has_value()) {
        // Queue empty: read again in 10 ms, not on every frame. Waking per frame (2 kHz) costs
        // the TCG guest's two vCPUs time the daemon needs; the 16 MiB buffer holds the batch.
        const auto now = std::chrono::steady_clock::now();
        if (now >= deadline)
          return false;
        std::this_thread::sleep_for(std::min<std::chrono::nanoseconds>(10ms, deadline - now));
        continue;
      }
      if (++frames % 256 == 0)
        DrainLog();  // the daemon's log pipe must not fill up
      const auto* received = std::get_if<gateway::ReceivedFrame>(&**r);
      if (received == nullptr)
        continue;  // an error frame (not subscribed: none expected)
      const CanFrame& f = received->frame;
      const std::string text = protocol::ToString(f);
      if (f.id == 0x080) {
        EXPECT_EQ(f.len, 1) << text;
        if (f.data[0] != expected_counter)
          ++counter_gaps;
        expected_counter = f.data[0] % kCounterOverflow + 1;
        ++syncs;
        last_sync_ns = received->timestamp.count();
        sync_ns.push_back(last_sync_ns);
        if (first_sync_ns == 0)
          first_sync_ns = last_sync_ns;
        max_outstanding = std::max(max_outstanding, syncs - tpdo2);
      } else if (f.id == 0x281) {
        // The i-th TPDO2 answers the i-th SYNC: it can lag behind, never run ahead.
        if (++tpdo2 > syncs)
          ++tpdo2_ahead;
        last_tpdo2_ns = received->timestamp.count();
        EXPECT_EQ(f.len, 6) << text;  // statusword + position
        const uint32_t sw = f.data[0] | (f.data[1] << 8);
        last_position = static_cast<int32_t>(f.data[2] | (f.data[3] << 8) | (f.data[4] << 16) |
                                             (uint32_t{f.data[5]} << 24));
        last_tpdo2 = text;
        if (sw & (1u << 12))
          saw_ack = true;
        if ((sw & (1u << 10)) && last_position >= 4095)
          (saw_ack ? saw_reached : saw_reached_before_ack) = true;
      } else if (f.id == 0x081) {
        if (emcys++ == 0)
          first_emcy = text;
      }
      if (done(text))
        return true;
    }
  };
  auto pump = [&](const std::string& until, std::chrono::milliseconds timeout) {
    return pump_until([&](const std::string& text) { return text == until; }, timeout);
  };
  auto rpdo2 = [&](const char* text) {
    auto frame = protocol::ParseCanFrame(text);
    ASSERT_TRUE(frame.has_value()) << text;
    EXPECT_EQ(bus->Send(*frame), gateway::CanTxQueue::SendOutcome::kSent) << text;
  };

  // RPDO2 = controlword (16) + target position (32). Enabled before the SYNC stream, so the
  // state machine's steps do not wait behind a SYNC backlog; the move itself runs under SYNC.
  rpdo2("301#060000000000");
  ASSERT_TRUE(pump("181#2102", 10s)) << "0x06 did not give ready to switch on";
  rpdo2("301#0F0000000000");
  ASSERT_TRUE(pump("181#3702", 10s)) << "0x0F did not give operation enabled";

  SyncProducer producer;
  producer.Start(kRunSyncs);
  // The first TPDO2 shows the daemon answering SYNC; then the set-point (queued behind the
  // few SYNCs sent meanwhile), done within ~0.3 s of the run, so most TPDO2s carry the arrival.
  ASSERT_TRUE(pump_until([&](const std::string&) { return tpdo2 > 0; }, 10s))
      << "no TPDO2 after " << syncs << " SYNC";
  rpdo2("301#1F0000100000");  // new set-point, target 4096
  EXPECT_TRUE(pump("181#3712", 20s)) << "no set-point acknowledge (bit 12)";
  rpdo2("301#0F0000100000");
  EXPECT_TRUE(pump("181#3706", 20s)) << "no target reached (bit 10)";
  // The producer stops after kRunSyncs; the daemon answers the SYNCs still queued: read
  // until every SYNC has its TPDO2 (a Debug daemon owes up to ~2,000 at ~260 Hz: 8 s).
  EXPECT_TRUE(pump_until([&](const std::string&) { return syncs >= kRunSyncs; }, 30s));
  const SyncProducer::Stats sent = producer.Join();
  EXPECT_TRUE(pump_until([&](const std::string&) { return tpdo2 >= syncs; }, 20s))
      << tpdo2 << " TPDO2 for " << syncs << " SYNC";
  pump_until([](const std::string&) { return false; },
             200ms);  // nothing more may come (a TPDO2 ahead of its SYNC would count here)
  const std::string counters = StopDaemon();

  const double span_s = static_cast<double>(last_sync_ns - first_sync_ns) * 1e-9;
  const double span_hz = span_s > 0 ? static_cast<double>(syncs - 1) / span_s : 0.0;
  const double rate_hz = FittedRateHz(sync_ns);
  // The daemon's pace: TPDO2s from the first SYNC to the last TPDO2 (its backlog included).
  const double answer_s = static_cast<double>(last_tpdo2_ns - first_sync_ns) * 1e-9;
  const double answer_hz = answer_s > 0 ? static_cast<double>(tpdo2) / answer_s : 0.0;
  std::printf(
      "SYNC: sent %lld, received %lld over %.3f s = %.1f Hz, fitted %.1f Hz (producer: SCHED_FIFO "
      "%s, %d late "
      "wake-ups, largest burst %lld, latest wake-up %.3f ms); TPDO2 %lld in %.3f s = %.1f Hz, most "
      "TPDO2 owed %lld; "
      "reader rcvbuf %d B, kernel_dropped %u; last TPDO2 %s\ndaemon: %s\n",
      static_cast<long long>(sent.sent),
      static_cast<long long>(syncs),
      span_s,
      span_hz,
      rate_hz,
      sent.fifo ? "yes" : "no",
      sent.late_wakeups,
      static_cast<long long>(sent.max_burst),
      static_cast<double>(sent.max_late_ns) * 1e-6,
      static_cast<long long>(tpdo2),
      answer_s,
      answer_hz,
      static_cast<long long>(max_outstanding),
      rcvbuf,
      bus->kernel_dropped(),
      last_tpdo2.c_str(),
      counters.c_str());

  EXPECT_EQ(sent.error, "");
  // Nothing lost: every SYNC sent reached the reader in order, the reader's socket and the
  // daemon's socket dropped nothing, and the daemon answered each SYNC with one TPDO2.
  EXPECT_EQ(bus->kernel_dropped(), 0u);
  EXPECT_EQ(ExitCounter(counters, "kernel_dropped"), 0) << counters;
  // The daemon took in every SYNC, besides NMT start, 6 SDO requests and 4 RPDO2s.
  EXPECT_EQ(ExitCounter(counters, "frames_in"), kRunSyncs + 1 + 6 + 4) << counters;
  EXPECT_EQ(sent.sent, kRunSyncs);
  EXPECT_EQ(syncs, kRunSyncs);
  EXPECT_EQ(counter_gaps, 0);
  EXPECT_EQ(tpdo2, kRunSyncs);
  EXPECT_EQ(tpdo2_ahead, 0);
  EXPECT_GE(rate_hz, kMinRateHz);
  EXPECT_EQ(emcys, 0) << first_emcy;
  // The move: acknowledged, then reached at the target, which the last TPDO2s report.
  EXPECT_TRUE(saw_ack) << "no TPDO2 with bit 12";
  EXPECT_TRUE(saw_reached) << "no TPDO2 with bit 10 after bit 12 at 4096";
  EXPECT_FALSE(saw_reached_before_ack);
  EXPECT_EQ(last_tpdo2, "281#370600100000");
  EXPECT_EQ(last_position, 4096);
}

}  // namespace
}  // namespace tvs::vcantest
