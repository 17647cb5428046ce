// A failed system call: errno plus what we were doing. Only gateway/ (the I/O edge) uses it.
#pragma once

#include <cerrno>
#include <string>

namespace tvs::gateway {

struct SysError {
  int err = 0;          // errno value (ENODEV, ENETDOWN, ENOBUFS, ...)
  std::string context;  // e.g. "bind vcan0"

  /// "bind vcan0: No such device (ENODEV)".
  std::string Describe() const;
};

/// Captures the current errno with `context`.
SysError LastSysError(std::string context);

}  // namespace tvs::gateway
