#include "gateway/posix_serial_port.h"

// <asm/termbits.h> (termios2, BOTHER) conflicts with glibc's <termios.h>, so this file uses
// only the kernel's definitions and ioctl().
#include <asm/termbits.h>
#include <fcntl.h>
#include <sys/ioctl.h>
#include <unistd.h>

namespace tvs::gateway {

PosixSerialPort::PosixSerialPort(int fd, std::string path, uint32_t baud)
    : fd_(fd), path_(std::move(path)), baud_(baud) {}

PosixSerialPort::~PosixSerialPort() {
  if (fd_ >= 0)
    ::close(fd_);
}

Result<std::unique_ptr<PosixSerialPort>, SysError> PosixSerialPort::Open(const std::string& path,
                                                                         uint32_t baud) {
  const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0)
    return Unexpected(LastSysError("open " + path));
  std::unique_ptr<PosixSerialPort> port(new PosixSerialPort(fd, path, baud));

  termios2 tio{};
  if (::ioctl(fd, TCGETS2, &tio) < 0)
    return Unexpected(LastSysError("TCGETS2 " + path));
  // Raw mode, as cfmakeraw() does, plus 8N1, receiver on, modem lines ignored.
  tio.c_iflag &= ~(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON | IXOFF);
  tio.c_oflag &= ~OPOST;
  tio.c_lflag &= ~(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
  tio.c_cflag &= ~(CSIZE | PARENB | CSTOPB | CRTSCTS | CBAUD);
  tio.c_cflag |= CS8 | CREAD | CLOCAL | BOTHER;
  tio.c_ispeed = baud;
  tio.c_ospeed = baud;
  // VMIN=1: with O_NONBLOCK an empty line then reads EAGAIN, and 0 only means hang-up
  // (VMIN=0 would make both read 0).
  tio.c_cc[VMIN] = 1;
  tio.c_cc[VTIME] = 0;
  if (::ioctl(fd, TCSETS2, &tio) < 0)
    return Unexpected(LastSysError("TCSETS2 " + path));
  return port;
}

Result<size_t, SysError> PosixSerialPort::Read(std::span<uint8_t> buffer) {
  for (;;) {
    const ssize_t n = ::read(fd_, buffer.data(), buffer.size());
    if (n > 0)
      return static_cast<size_t>(n);
    if (n == 0 && !buffer.empty()) {
      // O_NONBLOCK with no data gives EAGAIN; 0 means the line hung up (pty master closed,
      // USB device gone). Reported as EIO, like a vanished USB CDC device.
      return Unexpected(SysError{EIO, "read " + path_ + ": hung up"});
    }
    if (n == 0)
      return size_t{0};
    if (errno == EINTR)
      continue;
    if (errno == EAGAIN)
      return size_t{0};
    return Unexpected(LastSysError("read " + path_));
  }
}

Result<size_t, SysError> PosixSerialPort::Write(std::span<const uint8_t> bytes) {
  for (;;) {
    const ssize_t n = ::write(fd_, bytes.data(), bytes.size());
    if (n >= 0)
      return static_cast<size_t>(n);
    if (errno == EINTR)
      continue;
    if (errno == EAGAIN)
      return size_t{0};
    return Unexpected(LastSysError("write " + path_));
  }
}

Result<void, SysError> PosixSerialPort::SetDtr(bool on) {
  const int bits = TIOCM_DTR;
  if (::ioctl(fd_, on ? TIOCMBIS : TIOCMBIC, &bits) < 0) {
    return Unexpected(LastSysError("DTR on " + path_));
  }
  return {};
}

Result<void, SysError> PosixSerialPort::Flush() {
  if (::ioctl(fd_, TCFLSH, TCIOFLUSH) < 0)
    return Unexpected(LastSysError("flush " + path_));
  return {};
}

}  // namespace tvs::gateway
