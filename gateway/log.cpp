#include "gateway/log.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>

namespace tvs::gateway {
namespace {

LogLevel g_level = LogLevel::kInfo;

const char* LevelName(LogLevel level) {
  switch (level) {
    case LogLevel::kError:
      return "error";
    case LogLevel::kWarning:
      return "warning";
    case LogLevel::kNotice:
      return "notice";
    case LogLevel::kInfo:
      return "info";
    case LogLevel::kDebug:
      return "debug";
  }
  return "log";
}

bool UnderJournald() {
  static const bool journald = std::getenv("JOURNAL_STREAM") != nullptr;
  return journald;
}

}  // namespace

void SetLogLevel(LogLevel level) { g_level = level; }
LogLevel GetLogLevel() { return g_level; }

bool ParseLogLevel(std::string_view text, LogLevel* out) {
  for (LogLevel l : {LogLevel::kError,
                     LogLevel::kWarning,
                     LogLevel::kNotice,
                     LogLevel::kInfo,
                     LogLevel::kDebug}) {
    if (text == LevelName(l)) {
      *out = l;
      return true;
    }
  }
  return false;
}

void LogLine(LogLevel level, std::string_view message) {
  std::string line;
  if (UnderJournald()) {
    line = fmt::format("<{}>{}\n", static_cast<int>(level), message);
  } else {
    line = fmt::format("tvs-gatewayd: {}: {}\n", LevelName(level), message);
  }
  // One write per line so concurrent writers never interleave within a line.
  ssize_t ignored = ::write(STDERR_FILENO, line.data(), line.size());
  (void)ignored;
}

}  // namespace tvs::gateway
