// tvs-gatewayd's stored parameters (0x1010 "save") when the daemon is killed in the middle of
// a store, when the state directory's disk is full and when it is read-only (issue 17 item 4;
// label `vcan`: run through tools/vcan-vm, where the test runs as root on a real kernel and
// can mount a tiny tmpfs for the full and read-only cases).
//
// TVS_STORE_CRASH_ROUNDS sets the kill loop's rounds (default kCiRounds, sized for ≤ 60 s in
// the TCG guest; hand runs use hundreds); TVS_STORE_CRASH_SEED fixes the kill moments (default
// random; the seed is printed, so a failing run can be repeated).
#include <dirent.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/can_text.h"
#include "tests/support/subprocess.h"
#include "tests/support/vcan.h"

namespace tvs {
namespace {

using testsupport::Candump;
using testsupport::Cansend;
using testsupport::LeHex;
using testsupport::ParseLe;
using testsupport::Subprocess;
using namespace std::chrono_literals;

constexpr char kIface[] = "vcan0";
constexpr int kCiRounds = 15;
constexpr uint32_t kDefaultProfileVelocity = 1000;      // 0x6081 factory default, rpm
constexpr uint32_t kDefaultProfileAcceleration = 1000;  // 0x6083 factory default, rpm/s
constexpr char kSave[] = "2310100173617665";            // 0x1010:1 = "save"
constexpr char kSaveFailed[] = "581#8010100100000606";  // abort 0x06060000

std::vector<std::string> Files(const std::string& dir) {
  std::vector<std::string> names;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (const dirent* e = ::readdir(d)) {
      const std::string n = e->d_name;
      if (n != "." && n != "..")
        names.push_back(n);
    }
    ::closedir(d);
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::string Join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names)
    out += (out.empty() ? "" : " ") + n;
  return out.empty() ? "(empty)" : out;
}

std::string ReadFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

uint64_t EnvOr(const char* name, uint64_t fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? std::strtoull(v, nullptr, 0) : fallback;
}

class GatewaydStoreTest : public ::testing::Test {
 protected:
  void TearDown() override {
    if (gw_) {
      gw_->Signal(SIGTERM);
      EXPECT_EQ(gw_->Wait(10s), 0) << "daemon did not exit cleanly on SIGTERM";
      gw_.reset();
    }
    if (!mount_.empty())
      ::umount2(mount_.c_str(), MNT_DETACH);
    if (!dir_.empty())
      std::system(("rm -rf '" + dir_ + "'").c_str());
  }
  // A directory of its own beside the binaries: the repository is writable in the VM (a 9p
  // share of the host's disk, so fsync and rename take real time).
  void MakeDir() {
    dir_ = std::string(GW_BIN_DIR) + "/../store-crash." + std::to_string(::getpid());
    std::system(("rm -rf '" + dir_ + "'").c_str());
    ASSERT_EQ(::mkdir(dir_.c_str(), 0700), 0) << dir_;
    store_ = dir_ + "/params.bin";
  }
  // A tmpfs of `size` (root only: the VM's guest runs the tests as root).
  void MountTmpfs(const std::string& size) {
    char tmpl[] = "/tmp/tvs-store-fs-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    if (::mount("tvs-store-test", dir_.c_str(), "tmpfs", 0, ("size=" + size).c_str()) != 0) {
      const int err = errno;
      if (err == EPERM)
        GTEST_SKIP() << "mounting a tmpfs needs root (tools/vcan-vm runs the tests as root)";
      FAIL() << "mount tmpfs on " << dir_ << ": " << std::strerror(err);
    }
    mount_ = dir_;
    store_ = dir_ + "/params.bin";
  }
  // Starts the daemon (node 1, simulated axis) with --store and waits for its boot-up.
  // saw_save_confirmed_: a "save" confirmation (the previous daemon's last words) came first.
  void StartDaemon() {
    gw_ = std::make_unique<Subprocess>(
        testsupport::GatewaydArgv(GW_BIN_DIR, kIface, {"--backend", "sim", "--store", store_}),
        /*merge_stderr=*/true);
    saw_save_confirmed_ = false;
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      const std::string f = left.count() > 0 ? dump_.NextFrame(left) : "";
      ASSERT_FALSE(f.empty()) << "no boot-up message";
      if (f == "581#6010100100000000")
        saw_save_confirmed_ = true;
      if (f == "701#00")
        return;
    }
  }
  // Ends the daemon (SIGTERM, or SIGKILL) and returns everything it logged.
  std::string StopDaemon(int sig = SIGTERM) {
    gw_->Signal(sig);
    const auto status = gw_->Wait(10s);
    EXPECT_TRUE(status.has_value()) << "daemon still running after signal " << sig;
    if (sig == SIGTERM) {
      EXPECT_EQ(status, 0);
    }
    std::string log;
    while (auto line = gw_->ReadLine(2s))
      log += *line + "\n";
    gw_.reset();
    return log;
  }
  // Sends an SDO request to node 1 and returns its answer to that index and sub-index:
  // answers to earlier requests (a save answered just before a kill) are skipped.
  std::string Sdo(const std::string& data) {
    EXPECT_EQ(Cansend(kIface, "601#" + data), 0);
    const auto deadline = std::chrono::steady_clock::now() + 10s;
    while (std::chrono::steady_clock::now() < deadline) {
      const std::string r = dump_.NextStartingWith("581#", 10s);
      if (r.empty())
        break;
      if (r.size() == 20 && r.substr(6, 6) == data.substr(2, 6))
        return r;
    }
    return "";
  }
  uint32_t ReadU32(uint16_t index) {
    const std::string r = Sdo("40" + LeHex(index, 2) + "0000000000");
    EXPECT_EQ(r.substr(0, 12), "581#43" + LeHex(index, 2) + "00") << r;
    return r.size() == 20 ? ParseLe(r, 12, 4) : 0;
  }
  void WriteU32(uint16_t index, uint32_t value) {
    ASSERT_EQ(Sdo("23" + LeHex(index, 2) + "00" + LeHex(value, 4)),
              "581#60" + LeHex(index, 2) + "0000000000")
        << "0x" << std::hex << index << " = " << std::dec << value;
  }

  Candump dump_{kIface};
  std::unique_ptr<Subprocess> gw_;
  std::string dir_;
  std::string mount_;
  std::string store_;
  bool saw_save_confirmed_ = false;
};

// The loop the issue asks for: change two stored objects, save, SIGKILL 0-20 ms later,
// restart. Every start must bring back one round's pair, never a mix, and leave nothing but
// params.bin in the directory.
TEST_F(GatewaydStoreTest, KilledDuringSave_BootsWithOldOrNewCompleteSet_NoTemporariesLeft) {
  MakeDir();
  const int rounds = static_cast<int>(EnvOr("TVS_STORE_CRASH_ROUNDS", kCiRounds));
  const uint64_t seed = EnvOr("TVS_STORE_CRASH_SEED", std::random_device{}());
  std::printf("store crash loop: %d rounds, seed %llu (TVS_STORE_CRASH_SEED=%llu repeats it)\n",
              rounds,
              static_cast<unsigned long long>(seed),
              static_cast<unsigned long long>(seed));
  RecordProperty("seed", std::to_string(seed));
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> kill_after_us(0, 20000);

  // Round r writes velocity 101 + r % 800 and acceleration 2000 + 3 * (r % 800): distinct from
  // the previous round's and from the defaults, and the pair names its round.
  auto velocity = [](int r) { return static_cast<uint32_t>(101 + r % 800); };
  auto acceleration = [](int r) { return static_cast<uint32_t>(2000 + 3 * (r % 800)); };
  uint32_t stored_v = kDefaultProfileVelocity;  // what the last start loaded
  uint32_t stored_a = kDefaultProfileAcceleration;
  int new_set = 0, old_set = 0, confirmed = 0, logged_stored = 0, temporaries_removed = 0;
  bool last_logged_stored = false;
  const auto started = std::chrono::steady_clock::now();
  for (int r = 0; r <= rounds; ++r) {
    StartDaemon();
    if (HasFatalFailure())
      return;
    // What came back is the pair of the round before (its save completed) or the pair that
    // round started with (killed before the rename).
    const uint32_t v = ReadU32(0x6081);
    const uint32_t a = ReadU32(0x6083);
    if (r > 0) {
      const bool is_new = v == velocity(r - 1) && a == acceleration(r - 1);
      const bool is_old = v == stored_v && a == stored_a;
      ASSERT_TRUE(is_new || is_old)
          << "round " << r - 1 << " (seed " << seed << "): booted with 0x6081=" << v
          << " 0x6083=" << a << "; expected " << velocity(r - 1) << "/" << acceleration(r - 1)
          << " (new) or " << stored_v << "/" << stored_a << " (old)";
      ++(is_new ? new_set : old_set);
      // A save the master saw confirmed, or the daemon logged as done, was renamed into place.
      EXPECT_TRUE(is_new || !(saw_save_confirmed_ || last_logged_stored))
          << "round " << r - 1 << " (seed " << seed << "): save confirmed=" << saw_save_confirmed_
          << " logged=" << last_logged_stored << " but the old set came back";
      confirmed += saw_save_confirmed_ ? 1 : 0;
    }
    stored_v = v;
    stored_a = a;
    // The start-up removed what a killed store left: only params.bin, once a save completed.
    const std::vector<std::string> files = Files(dir_);
    if (v == kDefaultProfileVelocity) {
      EXPECT_TRUE(files.empty() || files == std::vector<std::string>{"params.bin"})
          << "round " << r << ": " << Join(files);
    } else {
      EXPECT_EQ(files, std::vector<std::string>{"params.bin"}) << "round " << r;
    }
    if (r == rounds)
      break;
    WriteU32(0x6081, velocity(r));
    WriteU32(0x6083, acceleration(r));
    ASSERT_EQ(Cansend(kIface, "601#" + std::string(kSave)), 0);
    std::this_thread::sleep_for(std::chrono::microseconds(kill_after_us(rng)));
    const std::string log = StopDaemon(SIGKILL);
    last_logged_stored = log.find("stored parameters in") != std::string::npos;
    logged_stored += last_logged_stored ? 1 : 0;
    if (const size_t at = log.find(" stale temporary file(s)"); at != std::string::npos) {
      const size_t n = log.rfind("removed ", at);
      temporaries_removed += n == std::string::npos ? 0 : std::atoi(log.c_str() + n + 8);
    }
  }
  const double s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  std::printf(
      "store crash loop: %d rounds in %.1f s: %d booted with the new set, %d with the old one; "
      "saves confirmed on the bus before the kill %d, logged complete %d; stale temporaries "
      "removed at start-up %d\n",
      rounds,
      s,
      new_set,
      old_set,
      confirmed,
      logged_stored,
      temporaries_removed);
  (void)StopDaemon();
}

// What an earlier version's killed stores left (pid-suffixed, some empty) and this version's
// temporary go at start-up, with a log line; files that only look alike stay.
TEST_F(GatewaydStoreTest, StaleTemporaries_RemovedAtStartUp_OthersKept) {
  MakeDir();
  for (const char* name : {"params.bin.tmp",
                           "params.bin.tmp.1234",
                           "params.bin.tmp.99",
                           "params.bin.tmp.12ab",
                           "params.bin.chip1.tmp",
                           "notes.txt"}) {
    std::ofstream(dir_ + "/" + name);
  }
  StartDaemon();
  const std::string log = StopDaemon();
  EXPECT_NE(log.find("removed 3 stale temporary file(s) of " + store_), std::string::npos) << log;
  EXPECT_EQ(Join(Files(dir_)), "notes.txt params.bin.chip1.tmp params.bin.tmp.12ab");
}

// A truncated file (as a torn write would leave without the rename) is refused: defaults.
TEST_F(GatewaydStoreTest, TruncatedFile_RefusedWithLogLine_DefaultsApply) {
  MakeDir();
  StartDaemon();
  WriteU32(0x6081, 222);
  ASSERT_EQ(Sdo(kSave), "581#6010100100000000");
  (void)StopDaemon();
  const std::string whole = ReadFile(store_);
  ASSERT_GT(whole.size(), 20u);
  std::ofstream(store_, std::ios::binary | std::ios::trunc) << whole.substr(0, whole.size() / 2);
  StartDaemon();
  EXPECT_EQ(ReadU32(0x6081), kDefaultProfileVelocity);
  const std::string log = StopDaemon();
  EXPECT_NE(log.find("refused stored parameters in " + store_), std::string::npos) << log;
  EXPECT_NE(log.find("length does not match"), std::string::npos) << log;
}

// A full disk: the 0x1010 write is aborted with 0x06060000, params.bin keeps the set stored
// before, no temporary stays, the values in use stay as written, and a reset or restart brings
// back the stored set.
TEST_F(GatewaydStoreTest, DiskFull_SaveAborts06060000_OldFileUntouched) {
  MountTmpfs("64k");
  if (IsSkipped() || HasFatalFailure())
    return;
  StartDaemon();
  WriteU32(0x6081, 111);
  ASSERT_EQ(Sdo(kSave), "581#6010100100000000");
  const std::string before = ReadFile(store_);
  {
    // Fill the file system: the real ENOSPC, from the kernel.
    const std::string block(4096, 'f');
    std::FILE* f = std::fopen((dir_ + "/filler").c_str(), "wb");
    ASSERT_NE(f, nullptr);
    while (std::fwrite(block.data(), 1, block.size(), f) == block.size() && std::fflush(f) == 0) {
    }
    std::fclose(f);
  }
  WriteU32(0x6081, 333);
  EXPECT_EQ(Sdo(kSave), kSaveFailed);
  EXPECT_EQ(ReadU32(0x6081), 333u);  // in use: as written
  EXPECT_EQ(ReadFile(store_), before);
  EXPECT_EQ(Join(Files(dir_)), "filler params.bin");
  // NMT reset node: the stored set (111), not the value that could not be stored.
  ASSERT_EQ(Cansend(kIface, "000#8101"), 0);
  ASSERT_TRUE(dump_.WaitFor("701#00", 10s));
  EXPECT_EQ(ReadU32(0x6081), 111u);
  const std::string log = StopDaemon();
  EXPECT_NE(log.find("storing parameters failed"), std::string::npos) << log;
  EXPECT_NE(log.find("ENOSPC"), std::string::npos) << log;
  StartDaemon();
  EXPECT_EQ(ReadU32(0x6081), 111u);
}

// A read-only state directory: save and load are aborted with 0x06060000 and the file stays;
// a start-up that cannot remove a stale temporary there says so and still loads the stored set.
TEST_F(GatewaydStoreTest, ReadOnlyDirectory_SaveAndLoadAbort06060000_StoredSetStays) {
  MountTmpfs("64k");
  if (IsSkipped() || HasFatalFailure())
    return;
  auto remount = [&](unsigned long flags) {
    ASSERT_EQ(::mount("tvs-store-test", dir_.c_str(), "tmpfs", MS_REMOUNT | flags, "size=64k"), 0)
        << std::strerror(errno);
  };
  StartDaemon();
  WriteU32(0x6081, 111);
  ASSERT_EQ(Sdo(kSave), "581#6010100100000000");
  const std::string before = ReadFile(store_);
  remount(MS_RDONLY);
  WriteU32(0x6081, 333);
  EXPECT_EQ(Sdo(kSave), kSaveFailed);
  EXPECT_EQ(Sdo("231110016C6F6164"), "581#8011100100000606");  // 0x1011:1 = "load"
  EXPECT_EQ(ReadU32(0x6081), 333u);                            // in use: as written
  std::string log = StopDaemon();
  EXPECT_NE(log.find("create " + store_ + ".tmp: Read-only file system (EROFS)"), std::string::npos)
      << log;
  EXPECT_NE(log.find("restoring defaults failed"), std::string::npos) << log;
  EXPECT_EQ(ReadFile(store_), before);
  EXPECT_EQ(Join(Files(dir_)), "params.bin");

  remount(0);
  std::ofstream(store_ + ".tmp");  // as a killed store leaves it
  remount(MS_RDONLY);
  StartDaemon();
  EXPECT_EQ(ReadU32(0x6081), 111u);
  log = StopDaemon();
  EXPECT_NE(log.find("cannot remove stale temporaries of " + store_), std::string::npos) << log;
  EXPECT_EQ(Join(Files(dir_)), "params.bin params.bin.tmp");
}

}  // namespace
}  // namespace tvs
