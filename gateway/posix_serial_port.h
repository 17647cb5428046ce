// Raw termios serial port for the Arduino link (USB CDC /dev/ttyACM*, or lm629-sim's pty).
// Non-blocking, for the epoll loop. Any baud rate the driver supports, including the
// non-standard 250000 (set through termios2/BOTHER, since <termios.h> has no B250000).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "gateway/sys_error.h"
#include "protocol/result.h"

namespace tvs::gateway {

class PosixSerialPort {
 public:
  /// Opens `path` non-blocking, raw 8N1, no flow control, at `baud`.
  /// @returns ENOENT/EACCES/EBUSY from open (with the path), EINVAL if the driver refuses
  /// the baud rate, or ENOTTY when `path` is not a terminal.
  static Result<std::unique_ptr<PosixSerialPort>, SysError> Open(const std::string& path,
                                                                 uint32_t baud);
  ~PosixSerialPort();
  PosixSerialPort(const PosixSerialPort&) = delete;
  PosixSerialPort& operator=(const PosixSerialPort&) = delete;

  /// Reads what is available (0 when nothing is). EIO/ENXIO when the device vanished
  /// (USB unplugged, simulator gone): the caller closes and reopens.
  Result<size_t, SysError> Read(std::span<uint8_t> buffer);
  /// Writes as much as the kernel takes now (may be less than asked; 0 if its buffer is full).
  Result<size_t, SysError> Write(std::span<const uint8_t> bytes);
  /// Drives DTR: on an Arduino Mega, a DTR low→high edge resets the board.
  Result<void, SysError> SetDtr(bool on);
  /// Discards unread input and unsent output (after a reset or reconnect).
  Result<void, SysError> Flush();

  int fd() const { return fd_; }
  uint32_t baud() const { return baud_; }
  const std::string& path() const { return path_; }

 private:
  PosixSerialPort(int fd, std::string path, uint32_t baud);
  int fd_;
  std::string path_;
  uint32_t baud_;
};

}  // namespace tvs::gateway
