// Logging to stderr in a journald-friendly form. Under systemd (JOURNAL_STREAM set) each line
// starts with the sd-daemon priority prefix ("<3>" error ... "<7>" debug) so journald files it
// at the right level; on a terminal it reads "tvs-gatewayd: warning: ...". fmt formats, so a
// log call never throws on a bad argument at run time (format strings are checked at
// compile time).
#pragma once

#include <fmt/format.h>

#include <string_view>

namespace tvs::gateway {

enum class LogLevel : int { kError = 3, kWarning = 4, kNotice = 5, kInfo = 6, kDebug = 7 };

/// Lines above `level` (numerically greater) are dropped. Default kInfo.
void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();
/// Parses "error", "warning", "notice", "info", "debug".
bool ParseLogLevel(std::string_view text, LogLevel* out);

void LogLine(LogLevel level, std::string_view message);

template <typename... Args>
void Log(LogLevel level, fmt::format_string<Args...> format, Args&&... args) {
  if (static_cast<int>(level) > static_cast<int>(GetLogLevel()))
    return;
  LogLine(level, fmt::format(format, std::forward<Args>(args)...));
}

}  // namespace tvs::gateway
