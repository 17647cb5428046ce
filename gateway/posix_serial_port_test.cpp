// The serial adapter against a pseudo-terminal (the same path lm629-sim uses).
#include "gateway/posix_serial_port.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <pty.h>
#include <unistd.h>

#include <vector>

#include "protocol/result_matchers.h"

namespace tvs::gateway {
namespace {

using ::tvs::testing::IsOk;
using ::tvs::testing::IsOkAndHolds;

class PtyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char name[128];
    ASSERT_EQ(::openpty(&master_, &slave_, name, nullptr, nullptr), 0);
    path_ = name;
  }
  void TearDown() override {
    if (master_ >= 0)
      ::close(master_);
    if (slave_ >= 0)
      ::close(slave_);
  }
  int master_ = -1, slave_ = -1;
  std::string path_;
};

TEST_F(PtyTest, Open_AtEverySupportedBaud) {
  for (uint32_t baud : {115200u, 250000u, 500000u, 1000000u}) {
    auto port = PosixSerialPort::Open(path_, baud);
    ASSERT_THAT(port, IsOk()) << baud;
    EXPECT_EQ(port.value()->baud(), baud);
  }
}

TEST_F(PtyTest, BytesPassUnchangedInRawMode) {
  auto port = PosixSerialPort::Open(path_, 1000000);
  ASSERT_THAT(port, IsOk());
  // Bytes a cooked tty would mangle: CR, LF, XON/XOFF, ^C, 0x7E/0x7D framing bytes, NUL.
  const std::vector<uint8_t> bytes = {0x0D, 0x0A, 0x11, 0x13, 0x03, 0x7E, 0x7D, 0x00, 0xFF};
  ASSERT_THAT(port.value()->Write(bytes), IsOkAndHolds(bytes.size()));
  std::vector<uint8_t> got(bytes.size());
  size_t n = 0;
  while (n < got.size()) {
    pollfd p{master_, POLLIN, 0};
    ASSERT_EQ(::poll(&p, 1, 5000), 1);
    const ssize_t r = ::read(master_, got.data() + n, got.size() - n);
    ASSERT_GT(r, 0);
    n += static_cast<size_t>(r);
  }
  EXPECT_EQ(got, bytes);

  ASSERT_EQ(::write(master_, bytes.data(), bytes.size()), static_cast<ssize_t>(bytes.size()));
  std::vector<uint8_t> back(64);
  pollfd p{port.value()->fd(), POLLIN, 0};
  ASSERT_EQ(::poll(&p, 1, 5000), 1);
  auto r = port.value()->Read(back);
  ASSERT_THAT(r, IsOk());
  back.resize(r.value());
  EXPECT_EQ(back, bytes);
}

TEST_F(PtyTest, NothingToRead_ReturnsZero) {
  auto port = PosixSerialPort::Open(path_, 115200);
  ASSERT_THAT(port, IsOk());
  uint8_t buf[8];
  EXPECT_THAT(port.value()->Read(buf), IsOkAndHolds(0u));
}

TEST_F(PtyTest, OtherSideGone_ReadReportsEio) {
  auto port = PosixSerialPort::Open(path_, 115200);
  ASSERT_THAT(port, IsOk());
  ::close(master_);
  master_ = -1;
  uint8_t buf[8];
  auto r = port.value()->Read(buf);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, EIO) << r.error().Describe();
}

TEST(PosixSerialPort, MissingDevice_IsEnoentWithPath) {
  auto r = PosixSerialPort::Open("/dev/ttyNOSUCH9", 115200);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, ENOENT);
  EXPECT_EQ(r.error().context, "open /dev/ttyNOSUCH9");
}

TEST(PosixSerialPort, NotATerminal_IsEnotty) {
  auto r = PosixSerialPort::Open("/dev/null", 115200);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, ENOTTY);
}

}  // namespace
}  // namespace tvs::gateway
