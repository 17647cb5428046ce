#include "gateway/atomic_file.h"

#include <dirent.h>
#include <fcntl.h>
#include <unistd.h>

#include <cstring>

namespace tvs::gateway {
namespace {

constexpr char kTempSuffix[] = ".tmp";

std::string DirectoryOf(const std::string& path) {
  const size_t slash = path.rfind('/');
  if (slash == std::string::npos)
    return ".";
  if (slash == 0)
    return "/";
  return path.substr(0, slash);
}

std::string BaseNameOf(const std::string& path) {
  const size_t slash = path.rfind('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

Result<void, SysError> WriteAll(const FileSyscalls& sys,
                                int fd,
                                std::span<const uint8_t> bytes,
                                const std::string& what) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = sys.write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR)
        continue;
      return Unexpected(LastSysError("write " + what));
    }
    if (n == 0) {
      // POSIX allows it only for a zero count; never loop on it.
      return Unexpected(SysError{EIO, "write " + what + " made no progress"});
    }
    done += static_cast<size_t>(n);
  }
  return {};
}

// `name` is `base` + ".tmp" or `base` + ".tmp." + one or more digits.
bool IsTemporaryOf(const std::string& name, const std::string& base) {
  const std::string tmp = base + kTempSuffix;
  if (name == tmp)
    return true;
  if (name.size() <= tmp.size() + 1 || name.compare(0, tmp.size(), tmp) != 0 ||
      name[tmp.size()] != '.') {
    return false;
  }
  for (size_t i = tmp.size() + 1; i < name.size(); ++i) {
    if (name[i] < '0' || name[i] > '9')
      return false;
  }
  return true;
}

}  // namespace

const FileSyscalls& RealFileSyscalls() {
  static const FileSyscalls real{
      .open = [](const char* path, int flags, mode_t mode) { return ::open(path, flags, mode); },
      .write = [](int fd, const void* buf, size_t count) { return ::write(fd, buf, count); },
      .fsync = [](int fd) { return ::fsync(fd); },
      .close = [](int fd) { return ::close(fd); },
      .rename = [](const char* from, const char* to) { return ::rename(from, to); },
      .unlink = [](const char* path) { return ::unlink(path); },
  };
  return real;
}

std::string TempPathFor(const std::string& path) { return path + kTempSuffix; }

Result<void, SysError> WriteFileAtomically(const std::string& path,
                                           std::span<const uint8_t> bytes,
                                           const FileSyscalls& sys) {
  const std::string tmp = TempPathFor(path);
  const int fd = sys.open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0)
    return Unexpected(LastSysError("create " + tmp));
  // Removes the temporary; says so in the error when even that fails.
  auto remove_tmp = [&](SysError e) -> Result<void, SysError> {
    if (sys.unlink(tmp.c_str()) < 0 && errno != ENOENT) {
      e.context +=
          " (and the temporary could not be removed: " + std::string(std::strerror(errno)) + ")";
    }
    return Unexpected(std::move(e));
  };
  if (auto w = WriteAll(sys, fd, bytes, tmp); !w) {
    sys.close(fd);
    return remove_tmp(w.error());
  }
  if (sys.fsync(fd) < 0) {
    SysError e = LastSysError("fsync " + tmp);
    sys.close(fd);
    return remove_tmp(std::move(e));
  }
  // close() may report a deferred write error (NFS, quota): the bytes are then not known good.
  if (sys.close(fd) < 0)
    return remove_tmp(LastSysError("close " + tmp));
  if (sys.rename(tmp.c_str(), path.c_str()) < 0)
    return remove_tmp(LastSysError("rename " + tmp + " to " + path));
  // Make the rename itself durable.
  const std::string dir = DirectoryOf(path);
  const int dfd = sys.open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC, 0);
  if (dfd < 0)
    return Unexpected(LastSysError("open directory " + dir + " (" + path + " was replaced)"));
  if (sys.fsync(dfd) < 0 && errno != EINVAL && errno != ENOTSUP) {
    SysError e = LastSysError("fsync directory " + dir + " (" + path + " was replaced)");
    sys.close(dfd);
    return Unexpected(std::move(e));
  }
  sys.close(dfd);
  return {};
}

Result<int, SysError> RemoveStaleTemporaries(const std::string& path) {
  const std::string dir = DirectoryOf(path);
  const std::string base = BaseNameOf(path);
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) {
    if (errno == ENOENT)
      return 0;
    return Unexpected(LastSysError("open directory " + dir));
  }
  int removed = 0;
  while (const dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (!IsTemporaryOf(name, base))
      continue;
    const std::string victim = dir + "/" + name;
    if (::unlink(victim.c_str()) < 0) {
      SysError err = LastSysError("remove " + victim);
      ::closedir(d);
      return Unexpected(std::move(err));
    }
    ++removed;
  }
  ::closedir(d);
  return removed;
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
