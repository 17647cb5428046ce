// Crash-safe file replacement for the stored parameter set (CiA 301 0x1010 "save"):
// write a temporary file in the same directory, fsync it, rename it over the target, fsync
// the directory. A crash at any point leaves either the old file or the new one, never a
// torn mix; a crash before the rename leaves the temporary, which RemoveStaleTemporaries
// (called by the daemon at start-up, before it loads the file) deletes.
//
// The temporary has one fixed name per target, TempPathFor(path) = path + ".tmp", created with
// O_EXCL (choice, rather than the pid suffix of earlier versions): a killed store can leave at
// most one file behind, whatever the number of kills; a start-up clean-up has exactly one name
// of its own to remove and never has to guess whether `params.bin.tmp.<pid>` belongs to a live
// process; and two writers of the same target (two daemons given one --store) can never write
// into the same temporary and rename a half-written file: the second one gets EEXIST and its
// store fails instead. The price: a stale temporary makes stores fail with EEXIST until the
// next start-up removes it (only a killed store, which implies a restart, leaves one).
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "gateway/sys_error.h"
#include "protocol/result.h"

namespace tvs::gateway {

/// The system calls WriteFileAtomically makes, as a seam for tests: each has the POSIX
/// signature and contract (-1 and errno on failure). Tests replace one to inject the failures
/// a test process cannot provoke for real here: it runs as root (chmod 0500 does not stop
/// root's writes) and may not mount a full or read-only file system.
struct FileSyscalls {
  std::function<int(const char* path, int flags, mode_t mode)> open;
  std::function<ssize_t(int fd, const void* buf, size_t count)> write;
  std::function<int(int fd)> fsync;
  std::function<int(int fd)> close;
  std::function<int(const char* from, const char* to)> rename;
  std::function<int(const char* path)> unlink;
};

/// The real system calls.
const FileSyscalls& RealFileSyscalls();

/// The temporary file WriteFileAtomically writes before renaming it over `path`.
std::string TempPathFor(const std::string& path);

/// Replaces `path` with `bytes` atomically: create TempPathFor(path) (O_EXCL), write all of
/// `bytes`, fsync, close, rename over `path`, fsync the directory.
/// Errors (SysError::err is the errno of the step that failed, its context names the step):
/// - before the rename (create: EACCES, EROFS, ENOENT, EEXIST when the temporary already
///   exists; write: ENOSPC, EFBIG, EDQUOT, EIO, and EIO for a write that makes no progress;
///   fsync, close, rename): the temporary is removed and `path` is untouched.
/// - after the rename (the directory cannot be opened or fsynced, EIO): `path` already holds
///   the new bytes, but that they survive a power loss is not confirmed. A file system that
///   cannot sync directories (EINVAL, ENOTSUP) is not an error.
Result<void, SysError> WriteFileAtomically(const std::string& path,
                                           std::span<const uint8_t> bytes,
                                           const FileSyscalls& sys = RealFileSyscalls());

/// Removes what an interrupted WriteFileAtomically(path, ...) left beside `path`:
/// TempPathFor(path), and `path` + ".tmp." + digits (the pid-suffixed temporaries of earlier
/// versions). Nothing else in the directory is touched. Returns how many files it removed (0
/// when the directory does not exist). Errors: the directory cannot be read (EACCES, ...), or
/// a matching file cannot be removed (the files found before it are removed).
Result<int, SysError> RemoveStaleTemporaries(const std::string& path);

/// Reads the whole file. ENOENT when it does not exist (callers treat that as "no stored set").
Result<std::vector<uint8_t>, SysError> ReadWholeFile(const std::string& path);

}  // namespace tvs::gateway
