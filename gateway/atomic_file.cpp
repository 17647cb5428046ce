#include "gateway/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

namespace tvs::gateway {
namespace {

std::string DirectoryOf(const std::string& path) {
  const size_t slash = path.rfind('/');
  if (slash == std::string::npos)
    return ".";
  if (slash == 0)
    return "/";
  return path.substr(0, slash);
}

Result<void, SysError> WriteAll(int fd, std::span<const uint8_t> bytes, const std::string& what) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR)
        continue;
      return Unexpected(LastSysError("write " + what));
    }
    done += static_cast<size_t>(n);
  }
  return {};
}

}  // namespace

Result<void, SysError> WriteFileAtomically(const std::string& path,
                                           std::span<const uint8_t> bytes) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0)
    return Unexpected(LastSysError("create " + tmp));
  auto fail = [&](SysError e) -> Result<void, SysError> {
    ::close(fd);
    ::unlink(tmp.c_str());
    return Unexpected(std::move(e));
  };
  if (auto w = WriteAll(fd, bytes, tmp); !w)
    return fail(w.error());
  if (::fsync(fd) < 0)
    return fail(LastSysError("fsync " + tmp));
  if (::close(fd) < 0) {
    SysError e = LastSysError("close " + tmp);
    ::unlink(tmp.c_str());
    return Unexpected(e);
  }
  if (::rename(tmp.c_str(), path.c_str()) < 0) {
    SysError e = LastSysError("rename " + tmp + " to " + path);
    ::unlink(tmp.c_str());
    return Unexpected(e);
  }
  // Make the rename itself durable.
  const std::string dir = DirectoryOf(path);
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return {};
}

Result<std::vector<uint8_t>, SysError> ReadWholeFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0)
    return Unexpected(LastSysError("open " + path));
  std::vector<uint8_t> out;
  uint8_t chunk[4096];
  for (;;) {
    const ssize_t n = ::read(fd, chunk, sizeof chunk);
    if (n < 0) {
      if (errno == EINTR)
        continue;
      SysError e = LastSysError("read " + path);
      ::close(fd);
      return Unexpected(e);
    }
    if (n == 0)
      break;
    out.insert(out.end(), chunk, chunk + n);
  }
  ::close(fd);
  return out;
}

}  // namespace tvs::gateway
