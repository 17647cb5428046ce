#include "gateway/serial_link.h"

#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <pty.h>
#include <unistd.h>

#include <deque>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "firmware/core/fake_hal.h"
#include "firmware/core/link_handler.h"
#include "lm629/operations.h"
#include "protocol/result_matchers.h"
#include "tests/support/subprocess.h"

namespace tvs::gateway {
namespace {

using firmware::DeviceConfig;
using firmware::LinkHandler;
using firmware::PinLm629Bus;
using firmware::testing::FakeHal;
using std::chrono::microseconds;
using std::chrono::milliseconds;
using tvs::testing::IsOk;

// The device end of a pty: the real firmware LinkHandler over FakeHal, serving the master side,
// with optional seeded byte corruption (both directions) and stalls (its output held back).
class PtyPeer {
 public:
  explicit PtyPeer(double corrupt_rate = 0.0, uint64_t seed = 1)
      : corrupt_rate_(corrupt_rate), rng_(seed) {
    char name[64] = {};
    EXPECT_EQ(::openpty(&master_, &slave_, name, nullptr, nullptr), 0);
    slave_name_ = name;
    ::fcntl(master_, F_SETFL, ::fcntl(master_, F_GETFL) | O_NONBLOCK);
    hal_.chip[0].busy_polls = 0;
  }
  ~PtyPeer() { CloseMaster(); }

  const std::string& slave_name() const { return slave_name_; }
  // Closes the test's own slave fd once the link has opened the slave, so only the link holds it.
  void CloseOurSlave() {
    if (slave_ >= 0)
      ::close(slave_);
    slave_ = -1;
  }
  void CloseMaster() {
    CloseOurSlave();
    if (master_ >= 0)
      ::close(master_);
    master_ = -1;
  }
  void Boot() { handler_.Start(); }
  // Holds the device's output until `until_us` (device clock).
  void StallUntil(uint32_t until_us) { stall_until_us_ = until_us; }

  // Moves bytes: master -> firmware -> master. `now_us` drives the firmware clock.
  void Service(uint32_t now_us) {
    hal_.now_us = now_us;
    uint8_t buf[512];
    for (;;) {
      const ssize_t n = ::read(master_, buf, sizeof buf);
      if (n <= 0)
        break;
      for (ssize_t i = 0; i < n; ++i)
        hal_.uart_rx.push_back(Corrupt(buf[i]));
    }
    handler_.Poll();
    for (uint8_t b : hal_.uart_tx)
      out_.push_back(Corrupt(b));
    hal_.uart_tx.clear();
    if (static_cast<int32_t>(now_us - stall_until_us_) < 0)
      return;
    while (!out_.empty()) {
      uint8_t chunk[512];
      size_t k = 0;
      while (k < sizeof chunk && k < out_.size()) {
        chunk[k] = out_[k];
        ++k;
      }
      const ssize_t w = ::write(master_, chunk, k);
      if (w <= 0)
        break;
      out_.erase(out_.begin(), out_.begin() + w);
    }
  }

  FakeHal& hal() { return hal_; }
  const LinkHandler& handler() const { return handler_; }
  uint64_t corrupted() const { return corrupted_; }

 private:
  uint8_t Corrupt(uint8_t b) {
    if (corrupt_rate_ > 0 && uniform_(rng_) < corrupt_rate_) {
      ++corrupted_;
      return static_cast<uint8_t>(b ^ (1u << (rng_() % 8)));
    }
    return b;
  }

  int master_ = -1;
  int slave_ = -1;
  std::string slave_name_;
  FakeHal hal_;
  PinLm629Bus<FakeHal> bus_{hal_};
  LinkHandler handler_{hal_, bus_, DeviceConfig{}};
  std::deque<uint8_t> out_;
  uint32_t stall_until_us_ = 0;
  double corrupt_rate_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  uint64_t corrupted_ = 0;
};

// A symlink the link opens by name, as lm629-sim --link makes one.
class LinkPath {
 public:
  LinkPath() {
    path_ = std::filesystem::temp_directory_path() /
            ("serial_link_test_" + std::to_string(::getpid()) + "_" + std::to_string(next_++));
    std::filesystem::remove(path_);
  }
  ~LinkPath() { std::filesystem::remove(path_); }
  void PointTo(const std::string& target) {
    std::filesystem::remove(path_);
    std::filesystem::create_symlink(target, path_);
  }
  std::string str() const { return path_.string(); }

 private:
  static inline int next_ = 0;
  std::filesystem::path path_;
};

SerialLinkConfig PtyConfig(const std::string& path) {
  SerialLinkConfig c;
  c.path = path;
  c.baud = 1000000;
  c.reset_on_open = false;  // a pty does not reset the peer: send hello at once
  return c;
}

class SerialLinkTest : public ::testing::Test {
 protected:
  SerialLinkTest() : loop_(EventLoop::Create().value()) {}

  // Runs the loop and the peer with the fake clock standing still.
  void Spin(PtyPeer& peer, int rounds = 20) {
    for (int i = 0; i < rounds; ++i) {
      ASSERT_THAT(loop_->RunOnce(milliseconds(2)), IsOk());
      peer.Service(DeviceUs());
      link_->Tick();
    }
  }
  uint32_t DeviceUs() const {
    return static_cast<uint32_t>(
        std::chrono::duration_cast<microseconds>(now_.time_since_epoch()).count());
  }
  void MakeLink(const std::string& path) {
    link_ = std::make_unique<SerialLink>(*loop_, PtyConfig(path), [this] { return now_; });
    link_->client().OnEvent([this](LinkEvent e) { events_.push_back(Describe(e)); });
  }

  LinkTimePoint now_{std::chrono::seconds(1)};
  std::unique_ptr<EventLoop> loop_;
  std::unique_ptr<SerialLink> link_;
  std::vector<std::string> events_;
};

TEST_F(SerialLinkTest, OpenPty_HandshakesAndRunsATransactionWithTheFirmware) {
  PtyPeer peer;
  LinkPath path;
  path.PointTo(peer.slave_name());
  MakeLink(path.str());
  link_->Start();
  ASSERT_TRUE(link_->port_open());
  peer.CloseOurSlave();
  Spin(peer);
  ASSERT_EQ(link_->client().state(), LinkState::kReady);
  EXPECT_EQ(link_->client().device_info()->chip_count, 1);

  for (uint8_t b : {0x00, 0x00, 0x00, 0x2A})
    peer.hal().chip[0].read_bytes.push_back(b);
  std::optional<int32_t> position;
  ASSERT_THAT(link_->client().Transact(
                  0,
                  lm629::MakeReadBatch(lm629::Lm629Command::kReadRealPosition),
                  now_,
                  [&](auto r) { position = lm629::DecodePositionReply(r.value()).value(); }),
              IsOk());
  link_->Flush();
  Spin(peer);
  EXPECT_EQ(position, 42);
  EXPECT_EQ(link_->opens(), 1u);
  EXPECT_THAT(events_, ::testing::ElementsAre("kConnected"));
}

TEST_F(SerialLinkTest, ResetOnOpen_WaitsForBootHelloThenHandshakes) {
  PtyPeer peer;
  LinkPath path;
  path.PointTo(peer.slave_name());
  SerialLinkConfig config = PtyConfig(path.str());
  config.reset_on_open = true;  // as a real Mega: opening the port reboots it
  link_ = std::make_unique<SerialLink>(*loop_, config, [this] { return now_; });
  link_->Start();
  peer.CloseOurSlave();
  Spin(peer, 5);
  EXPECT_EQ(link_->client().state(), LinkState::kWaitingForBoot);
  EXPECT_EQ(link_->NextDeadline(), now_ + milliseconds(2500));
  peer.Boot();  // the firmware's boot announcement, with the fake clock standing still
  Spin(peer);
  EXPECT_EQ(link_->client().state(), LinkState::kReady);
  EXPECT_EQ(link_->client().stats().boot_announcements, 1u);
  EXPECT_EQ(link_->client().stats().hello_sent, 1u);
}

TEST_F(SerialLinkTest, MissingPort_RetriesEvery500msThenOpens) {
  LinkPath path;
  MakeLink(path.str());
  link_->Start();
  EXPECT_FALSE(link_->port_open());
  EXPECT_EQ(link_->open_failures(), 1u);
  EXPECT_EQ(link_->NextDeadline(), now_ + milliseconds(500));
  now_ += milliseconds(499);
  link_->Tick();
  EXPECT_EQ(link_->open_failures(), 1u);
  now_ += milliseconds(1);
  link_->Tick();
  EXPECT_EQ(link_->open_failures(), 2u);

  PtyPeer peer;
  path.PointTo(peer.slave_name());
  now_ += milliseconds(500);
  link_->Tick();
  ASSERT_TRUE(link_->port_open());
  peer.CloseOurSlave();
  Spin(peer);
  EXPECT_EQ(link_->client().state(), LinkState::kReady);
}

TEST_F(SerialLinkTest, HangUp_ClosesFailsRequestsAndReconnectsToNewPeer) {
  LinkPath path;
  auto peer = std::make_unique<PtyPeer>();
  path.PointTo(peer->slave_name());
  MakeLink(path.str());
  link_->Start();
  peer->CloseOurSlave();
  Spin(*peer);
  ASSERT_EQ(link_->client().state(), LinkState::kReady);

  std::optional<LinkFailure> failure;
  peer->StallUntil(0xFFFFFFFF);  // the request is read but never answered
  ASSERT_THAT(link_->client().Transact(0,
                                       lm629::MakeReadStatusBatch(),
                                       now_,
                                       [&](auto r) {
                                         if (!r.has_value())
                                           failure = r.error();
                                       }),
              IsOk());
  link_->Flush();
  peer->CloseMaster();  // simulator killed / USB unplugged
  for (int i = 0; i < 20 && link_->port_open(); ++i)
    ASSERT_THAT(loop_->RunOnce(milliseconds(5)), IsOk());
  EXPECT_FALSE(link_->port_open());
  EXPECT_EQ(link_->hangups(), 1u);
  EXPECT_EQ(failure, LinkFailure{LinkError::kNotConnected});
  EXPECT_EQ(link_->client().state(), LinkState::kDisconnected);
  EXPECT_EQ(link_->NextDeadline(), now_ + milliseconds(500));

  // The simulator restarts on a new pty; the symlink follows it.
  peer = std::make_unique<PtyPeer>();
  path.PointTo(peer->slave_name());
  now_ += milliseconds(500);
  link_->Tick();
  ASSERT_TRUE(link_->port_open());
  peer->CloseOurSlave();
  Spin(*peer);
  EXPECT_EQ(link_->client().state(), LinkState::kReady);
  EXPECT_EQ(link_->opens(), 2u);
  EXPECT_THAT(events_, ::testing::ElementsAre("kConnected", "kDisconnected", "kConnected"));
}

// End to end through a real pty with the real clock, against the firmware LinkHandler with 1 %
// of the bytes corrupted each way and random stalls of the device's output: 500 requests
// (alternating an exclusive write with a unique breakpoint value, and a pipelined burst of
// status reads) must each complete exactly once, in order, and the statistics must count the
// faults. Real time, but bounded: about 1-3 s.
TEST(SerialLinkEndToEnd, FiveHundredRequests_CorruptedPty_EachCompletesOnceInOrder) {
  auto loop = EventLoop::Create().value();
  PtyPeer peer(0.01, 42);
  LinkPath path;
  path.PointTo(peer.slave_name());
  SerialLinkConfig config = PtyConfig(path.str());
  config.manage_loop_deadline = true;
  // Generous retries: the build machines are shared and loaded, and a late reply must not turn
  // into a kTimeout here (retries are still forced by the corruption).
  config.client.timeout_margin = milliseconds(5);
  config.client.max_retries = 20;
  SerialLink link(*loop, config);
  link.Start();
  ASSERT_TRUE(link.port_open());
  peer.CloseOurSlave();
  const auto t0 = std::chrono::steady_clock::now();
  auto device_us = [&] {
    return static_cast<uint32_t>(
        std::chrono::duration_cast<microseconds>(std::chrono::steady_clock::now() - t0).count());
  };
  std::mt19937 rng(7);
  auto spin_once = [&] {
    ASSERT_THAT(loop->RunOnce(milliseconds(1)), IsOk());
    const uint32_t now = device_us();
    if (rng() % 200 == 0)
      peer.StallUntil(now + 2000 + rng() % 8000);  // 2-10 ms stall
    peer.Service(now);
  };
  while (link.client().state() != LinkState::kReady &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5))
    spin_once();
  ASSERT_EQ(link.client().state(), LinkState::kReady);

  constexpr int kRequests = 500;
  std::vector<int> completed;  // request index, in completion order
  int failures = 0;
  int submitted = 0;
  auto submit = [&](int i) {
    auto done = [&, i](Result<std::span<const uint8_t>, LinkFailure> r) {
      if (!r.has_value()) {
        ++failures;
        ADD_FAILURE() << "request " << i << ": " << r.error();
      }
      completed.push_back(i);
    };
    Result<void, LinkFailure> ok;
    if (i % 5 == 0) {
      // A write with a unique effect: SBPA with the request's own value.
      ok = link.client().Transact(
          0,
          lm629::MakeBreakpointBatch(1000 + i, lm629::Reference::kAbsolute).value(),
          std::chrono::steady_clock::now(),
          done);
    } else {
      ok = link.client().Transact(
          0, lm629::MakeReadStatusBatch(), std::chrono::steady_clock::now(), done);
    }
    ASSERT_THAT(ok, IsOk());
    ++submitted;
  };
  while (static_cast<int>(completed.size()) < kRequests &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(30)) {
    while (submitted < kRequests && link.client().queued() < 8)
      submit(submitted);
    link.Flush();
    spin_once();
  }
  ASSERT_EQ(static_cast<int>(completed.size()), kRequests);
  EXPECT_EQ(failures, 0);
  for (int i = 0; i < kRequests; ++i)
    ASSERT_EQ(completed[i], i);
  // Every write reached the chip exactly once, in order.
  std::string expected;
  for (int i = 0; i < kRequests; i += 5) {
    const uint32_t v = static_cast<uint32_t>(1000 + i);
    char buf[64];
    std::snprintf(buf,
                  sizeof buf,
                  "0:C 20 0:W %02X 0:W %02X 0:W %02X 0:W %02X ",
                  v >> 24,
                  (v >> 16) & 0xFF,
                  (v >> 8) & 0xFF,
                  v & 0xFF);
    expected += buf;
  }
  std::string writes;
  for (const std::string& e : peer.hal().events()) {
    if (e.rfind("0:C", 0) == 0 || e.rfind("0:W", 0) == 0)
      writes += e + " ";
  }
  EXPECT_EQ(writes, expected);
  const LinkStats& s = link.client().stats();
  EXPECT_GT(peer.corrupted(), 0u);
  EXPECT_GT(s.crc_errors + s.framing_errors, 0u);
  EXPECT_GT(s.retries, 0u);
  EXPECT_EQ(s.timeouts, 0u);
  EXPECT_GT(peer.handler().stats().duplicates, 0u);
  std::printf(
      "e2e: %d requests, %llu retries, %llu crc errors, %llu framing, %llu duplicates, "
      "device duplicates %u, p50 %lld us, p99 %lld us\n",
      kRequests,
      static_cast<unsigned long long>(s.retries),
      static_cast<unsigned long long>(s.crc_errors),
      static_cast<unsigned long long>(s.framing_errors),
      static_cast<unsigned long long>(s.duplicates),
      peer.handler().stats().duplicates,
      static_cast<long long>(link.client().RttPercentile(0.5)->count()),
      static_cast<long long>(link.client().RttPercentile(0.99)->count()));
}

#ifdef GW_LM629_SIM_PTY
// End to end against lm629-sim's pty mode (the simulated Arduino running the real firmware core
// over the LM629 chip model) at 1,000,000 baud, with 1 % of the bytes corrupted each way and a
// 5 ms stall every 300 ms. Every fifth request is a relative move (LTRJ position +k, STT): if
// any were executed twice (or not at all) the chip's final target would differ from the sum of
// the moves, so the final desired position (RDDP) proves exactly-once; the reads in between are
// pipelined. Completions must arrive in submission order.
TEST(SerialLinkSim, FiveHundredRequests_Lm629SimCorruptAndStall_EachOnceInOrder) {
  LinkPath path;
  testsupport::Subprocess sim({GW_LM629_SIM_PTY,
                               "--link",
                               path.str(),
                               "--baud",
                               "1000000",
                               "--corrupt-rate",
                               "0.01",
                               "--seed",
                               "3",
                               "--stall-ms",
                               "5",
                               "--stall-every-ms",
                               "300",
                               "--tick-us",
                               "200"},
                              /*merge_stderr=*/true);
  const auto banner = sim.ReadLine(std::chrono::seconds(10));
  ASSERT_TRUE(banner.has_value());
  ASSERT_NE(banner->find("lm629-sim: pty"), std::string::npos) << *banner;

  auto loop = EventLoop::Create().value();
  SerialLinkConfig config;
  config.path = path.str();
  config.baud = 1000000;
  config.reset_on_open = true;  // the simulator reboots its Arduino when the pty is opened
  config.boot_wait = milliseconds(1000);
  config.manage_loop_deadline = true;
  config.client.timeout_margin = milliseconds(5);
  config.client.max_retries = 20;
  SerialLink link(*loop, config);
  link.Start();
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::steady_clock::now() - t0; };
  while (link.client().state() != LinkState::kReady && elapsed() < std::chrono::seconds(10))
    ASSERT_THAT(loop->RunOnce(milliseconds(5)), IsOk());
  ASSERT_EQ(link.client().state(), LinkState::kReady);
  auto now = [] { return std::chrono::steady_clock::now(); };

  // Acceleration 1 count/sample^2, velocity 50 counts/sample (16.16), no move yet.
  lm629::TrajectoryParams init;
  init.acceleration = 1u << 16;
  init.velocity = 50u << 16;
  init.position = 0;
  init.position_reference = lm629::Reference::kRelative;
  bool init_done = false;
  ASSERT_THAT(link.client().Transact(0,
                                     lm629::MakeLoadAndStartBatch(init).value(),
                                     now(),
                                     [&](auto r) {
                                       EXPECT_THAT(r, IsOk());
                                       init_done = true;
                                     }),
              IsOk());
  link.Flush();
  while (!init_done && elapsed() < std::chrono::seconds(20))
    ASSERT_THAT(loop->RunOnce(milliseconds(5)), IsOk());
  ASSERT_TRUE(init_done);

  constexpr int kRequests = 500;
  std::vector<int> completed;
  int failures = 0;
  int submitted = 0;
  int32_t expected_target = 0;
  auto submit = [&](int i) {
    auto done = [&, i](Result<std::span<const uint8_t>, LinkFailure> r) {
      if (!r.has_value()) {
        ++failures;
        ADD_FAILURE() << "request " << i << ": " << r.error();
      } else if (i % 5 == 0) {
        EXPECT_THAT(lm629::CheckStartReply(*r), IsOk()) << "request " << i;
      } else {
        EXPECT_THAT(lm629::DecodePositionReply(*r), IsOk()) << "request " << i;
      }
      completed.push_back(i);
    };
    Result<void, LinkFailure> ok;
    if (i % 5 == 0) {
      lm629::TrajectoryParams move;
      move.position = i + 1;
      move.position_reference = lm629::Reference::kRelative;
      expected_target += i + 1;
      ok = link.client().Transact(0, lm629::MakeLoadAndStartBatch(move).value(), now(), done);
    } else {
      ok = link.client().Transact(
          0, lm629::MakeReadBatch(lm629::Lm629Command::kReadDesiredPosition), now(), done);
    }
    ASSERT_THAT(ok, IsOk());
    ++submitted;
  };
  while (static_cast<int>(completed.size()) < kRequests && elapsed() < std::chrono::seconds(60)) {
    while (submitted < kRequests && link.client().queued() < 8)
      submit(submitted);
    link.Flush();
    ASSERT_THAT(loop->RunOnce(milliseconds(5)), IsOk());
  }
  ASSERT_EQ(static_cast<int>(completed.size()), kRequests);
  EXPECT_EQ(failures, 0);
  for (int i = 0; i < kRequests; ++i)
    ASSERT_EQ(completed[i], i);

  // Wait for the motion to end: the desired position must settle on the sum of the moves.
  std::optional<int32_t> desired;
  for (int attempt = 0; attempt < 200 && desired != expected_target; ++attempt) {
    bool done = false;
    ASSERT_THAT(
        link.client().Transact(0,
                               lm629::MakeReadBatch(lm629::Lm629Command::kReadDesiredPosition),
                               now(),
                               [&](auto r) {
                                 done = true;
                                 if (r.has_value())
                                   desired = lm629::DecodePositionReply(*r).value();
                               }),
        IsOk());
    link.Flush();
    while (!done && elapsed() < std::chrono::seconds(90))
      ASSERT_THAT(loop->RunOnce(milliseconds(5)), IsOk());
    if (desired != expected_target) {
      const auto until = std::chrono::steady_clock::now() + milliseconds(20);
      while (std::chrono::steady_clock::now() < until)
        ASSERT_THAT(loop->RunOnce(milliseconds(5)), IsOk());
    }
  }
  EXPECT_EQ(desired, expected_target);
  const LinkStats& s = link.client().stats();
  EXPECT_GT(s.crc_errors + s.framing_errors, 0u);
  EXPECT_GT(s.retries, 0u);
  EXPECT_EQ(s.timeouts, 0u);
  std::printf(
      "sim e2e: %d requests, target %d, %llu retries, %llu crc, %llu framing, "
      "%llu duplicates, p50 %lld us, p99 %lld us\n",
      kRequests,
      expected_target,
      static_cast<unsigned long long>(s.retries),
      static_cast<unsigned long long>(s.crc_errors),
      static_cast<unsigned long long>(s.framing_errors),
      static_cast<unsigned long long>(s.duplicates),
      static_cast<long long>(link.client().RttPercentile(0.5)->count()),
      static_cast<long long>(link.client().RttPercentile(0.99)->count()));
}
#endif  // GW_LM629_SIM_PTY

}  // namespace
}  // namespace tvs::gateway
