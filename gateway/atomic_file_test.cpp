#include "gateway/atomic_file.h"

#include <dirent.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "protocol/result_matchers.h"

namespace tvs::gateway {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::tvs::testing::IsOk;
using ::tvs::testing::IsOkAndHolds;

class AtomicFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/tvs-atomic-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    path_ = dir_ + "/params.bin";
  }
  void TearDown() override {
    ::chmod(dir_.c_str(), 0700);
    std::system(("rm -rf " + dir_).c_str());
  }
  // Names in the directory, sorted.
  std::vector<std::string> Files() const {
    std::vector<std::string> names;
    DIR* d = ::opendir(dir_.c_str());
    while (dirent* e = ::readdir(d)) {
      if (std::string(e->d_name) != "." && std::string(e->d_name) != "..")
        names.push_back(e->d_name);
    }
    ::closedir(d);
    std::sort(names.begin(), names.end());
    return names;
  }
  void Touch(const std::string& name) { std::ofstream(dir_ + "/" + name) << "x"; }
  // The target holds {5} before every failure test.
  void WriteOld() {
    const uint8_t old_bytes[] = {5};
    ASSERT_THAT(WriteFileAtomically(path_, old_bytes), IsOk());
  }
  void ExpectOldFileOnly() {
    EXPECT_THAT(ReadWholeFile(path_), IsOkAndHolds(ElementsAre(5)));
    EXPECT_EQ(Files(), std::vector<std::string>{"params.bin"}) << "temporary left behind";
  }
  std::string dir_;
  std::string path_;
  const std::vector<uint8_t> new_bytes_ = std::vector<uint8_t>(300, 0xA5);
};

TEST_F(AtomicFileTest, Write_ThenRead_GivesSameBytes) {
  const uint8_t bytes[] = {1, 2, 3, 0xFF};
  ASSERT_THAT(WriteFileAtomically(path_, bytes), IsOk());
  EXPECT_THAT(ReadWholeFile(path_), IsOkAndHolds(ElementsAre(1, 2, 3, 0xFF)));
  EXPECT_EQ(Files(), std::vector<std::string>{"params.bin"});  // no temporary left behind
}

TEST_F(AtomicFileTest, Replace_KeepsOnlyNewContent) {
  const uint8_t old_bytes[] = {9, 9, 9, 9, 9, 9};
  const uint8_t new_bytes[] = {7};
  ASSERT_THAT(WriteFileAtomically(path_, old_bytes), IsOk());
  ASSERT_THAT(WriteFileAtomically(path_, new_bytes), IsOk());
  EXPECT_THAT(ReadWholeFile(path_), IsOkAndHolds(ElementsAre(7)));
}

TEST_F(AtomicFileTest, TempPath_IsFixedPerTarget) {
  EXPECT_EQ(TempPathFor("/var/lib/tvs-gatewayd/params.bin"),
            "/var/lib/tvs-gatewayd/params.bin.tmp");
}

TEST_F(AtomicFileTest, MissingDirectory_FailsEnoentAndKeepsOldFile) {
  WriteOld();
  auto r = WriteFileAtomically(dir_ + "/missing/params.bin", new_bytes_);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, ENOENT);
  ExpectOldFileOnly();
}

// Another writer's (or a killed store's) temporary is never written into or renamed.
TEST_F(AtomicFileTest, TemporaryExists_FailsEexistAndTouchesNeither) {
  WriteOld();
  Touch("params.bin.tmp");
  auto r = WriteFileAtomically(path_, new_bytes_);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, EEXIST);
  EXPECT_THAT(ReadWholeFile(path_), IsOkAndHolds(ElementsAre(5)));
  EXPECT_THAT(ReadWholeFile(path_ + ".tmp"), IsOkAndHolds(ElementsAre('x')));
}

TEST_F(AtomicFileTest, RemoveStaleTemporaries_RemovesOnlyThisTargetsTemporaries) {
  WriteOld();
  for (const char* name : {"params.bin.tmp",        // this version's temporary
                           "params.bin.tmp.4242",   // an earlier version's, pid-suffixed
                           "params.bin.tmp.1",      // likewise
                           "params.bin.tmp.12ab",   // not digits: not ours
                           "params.bin.tmp.",       // no pid: not ours
                           "params.bin.tmpx",       // not ours
                           "params.bin.chip1.tmp",  // node 2's store (params.bin.chip1)
                           "params.bin.chip1",      // node 2's store itself
                           "other.bin.tmp",         // another file's temporary
                           "xparams.bin.tmp"}) {    // a longer name
    Touch(name);
  }
  EXPECT_THAT(RemoveStaleTemporaries(path_), IsOkAndHolds(3));
  EXPECT_EQ(Files(),
            (std::vector<std::string>{"other.bin.tmp",
                                      "params.bin",
                                      "params.bin.chip1",
                                      "params.bin.chip1.tmp",
                                      "params.bin.tmp.",
                                      "params.bin.tmp.12ab",
                                      "params.bin.tmpx",
                                      "xparams.bin.tmp"}));
  EXPECT_THAT(ReadWholeFile(path_), IsOkAndHolds(ElementsAre(5)));
  EXPECT_THAT(RemoveStaleTemporaries(path_), IsOkAndHolds(0));
  // The store works again.
  ASSERT_THAT(WriteFileAtomically(path_, new_bytes_), IsOk());
}

TEST_F(AtomicFileTest, RemoveStaleTemporaries_MissingDirectory_IsZero) {
  EXPECT_THAT(RemoveStaleTemporaries(dir_ + "/missing/params.bin"), IsOkAndHolds(0));
}

TEST_F(AtomicFileTest, MissingFile_IsEnoent) {
  auto r = ReadWholeFile(dir_ + "/nothing");
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, ENOENT);
}

// --- Failures injected through the FileSyscalls seam (the file operations stay real). ---

// Fails the create of the temporary (EROFS, read-only state directory; EACCES, no write
// permission): nothing was created.
TEST_F(AtomicFileTest, CreateFails_ReadOnlyOrNoPermission_OldFileUntouched) {
  for (int err : {EROFS, EACCES}) {
    WriteOld();
    FileSyscalls sys = RealFileSyscalls();
    sys.open = [&](const char* p, int flags, mode_t mode) {
      if ((flags & O_CREAT) != 0) {
        errno = err;
        return -1;
      }
      return RealFileSyscalls().open(p, flags, mode);
    };
    auto r = WriteFileAtomically(path_, new_bytes_, sys);
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().err, err);
    EXPECT_THAT(r.error().context, HasSubstr("create " + path_ + ".tmp"));
    ExpectOldFileOnly();
  }
}

// A short write (half the bytes), then ENOSPC: the half-written temporary is removed.
TEST_F(AtomicFileTest, ShortWriteThenDiskFull_TemporaryRemovedOldFileUntouched) {
  WriteOld();
  FileSyscalls sys = RealFileSyscalls();
  int calls = 0;
  sys.write = [&](int fd, const void* buf, size_t count) -> ssize_t {
    if (calls++ == 0)
      return RealFileSyscalls().write(fd, buf, count / 2);
    errno = ENOSPC;
    return -1;
  };
  auto r = WriteFileAtomically(path_, new_bytes_, sys);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, ENOSPC);
  EXPECT_EQ(calls, 2);
  ExpectOldFileOnly();
}

TEST_F(AtomicFileTest, WriteMakesNoProgress_FailsEioInsteadOfLooping) {
  WriteOld();
  FileSyscalls sys = RealFileSyscalls();
  sys.write = [](int, const void*, size_t) -> ssize_t { return 0; };
  auto r = WriteFileAtomically(path_, new_bytes_, sys);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, EIO);
  ExpectOldFileOnly();
}

TEST_F(AtomicFileTest, WriteInterrupted_IsRetried) {
  FileSyscalls sys = RealFileSyscalls();
  int calls = 0;
  sys.write = [&](int fd, const void* buf, size_t count) -> ssize_t {
    if (calls++ == 0) {
      errno = EINTR;
      return -1;
    }
    return RealFileSyscalls().write(fd, buf, count);
  };
  ASSERT_THAT(WriteFileAtomically(path_, new_bytes_, sys), IsOk());
  EXPECT_THAT(ReadWholeFile(path_), IsOkAndHolds(new_bytes_));
}

TEST_F(AtomicFileTest, FsyncFails_TemporaryRemovedOldFileUntouched) {
  WriteOld();
  FileSyscalls sys = RealFileSyscalls();
  sys.fsync = [](int) {
    errno = EIO;
    return -1;
  };
  auto r = WriteFileAtomically(path_, new_bytes_, sys);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, EIO);
  EXPECT_THAT(r.error().context, HasSubstr("fsync " + path_ + ".tmp"));
  ExpectOldFileOnly();
}

// close() reporting a deferred write error (NFS, quota): the descriptor is gone all the same.
TEST_F(AtomicFileTest, CloseFails_TemporaryRemovedOldFileUntouched) {
  WriteOld();
  FileSyscalls sys = RealFileSyscalls();
  sys.close = [](int fd) {
    ::close(fd);
    errno = EDQUOT;
    return -1;
  };
  auto r = WriteFileAtomically(path_, new_bytes_, sys);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, EDQUOT);
  ExpectOldFileOnly();
}

TEST_F(AtomicFileTest, RenameFails_TemporaryRemovedOldFileUntouched) {
  WriteOld();
  FileSyscalls sys = RealFileSyscalls();
  sys.rename = [](const char*, const char*) {
    errno = EROFS;
    return -1;
  };
  auto r = WriteFileAtomically(path_, new_bytes_, sys);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, EROFS);
  ExpectOldFileOnly();
}

TEST_F(AtomicFileTest, TemporaryCannotBeRemoved_ErrorSaysSo) {
  WriteOld();
  FileSyscalls sys = RealFileSyscalls();
  sys.rename = [](const char*, const char*) {
    errno = EACCES;
    return -1;
  };
  sys.unlink = [](const char*) {
    errno = EROFS;
    return -1;
  };
  auto r = WriteFileAtomically(path_, new_bytes_, sys);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, EACCES);
  EXPECT_THAT(r.error().context, HasSubstr("the temporary could not be removed"));
  // The next start-up removes it.
  EXPECT_THAT(RemoveStaleTemporaries(path_), IsOkAndHolds(1));
  ExpectOldFileOnly();
}

// After the rename the new bytes are in place: a failed directory fsync is reported (their
// durability is not confirmed), but there is nothing to undo.
TEST_F(AtomicFileTest, DirectoryFsyncFails_ReportedNewFileInPlace) {
  WriteOld();
  FileSyscalls sys = RealFileSyscalls();
  sys.fsync = [](int fd) {
    struct stat st {};
    if (::fstat(fd, &st) == 0 && S_ISDIR(st.st_mode)) {
      errno = EIO;
      return -1;
    }
    return ::fsync(fd);
  };
  auto r = WriteFileAtomically(path_, new_bytes_, sys);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, EIO);
  EXPECT_THAT(r.error().context, HasSubstr("was replaced"));
  EXPECT_THAT(ReadWholeFile(path_), IsOkAndHolds(new_bytes_));
  EXPECT_EQ(Files(), std::vector<std::string>{"params.bin"});
}

// A file system that cannot sync directories answers EINVAL: not an error.
TEST_F(AtomicFileTest, DirectoryFsyncUnsupported_IsSuccess) {
  FileSyscalls sys = RealFileSyscalls();
  sys.fsync = [](int fd) {
    struct stat st {};
    if (::fstat(fd, &st) == 0 && S_ISDIR(st.st_mode)) {
      errno = EINVAL;
      return -1;
    }
    return ::fsync(fd);
  };
  ASSERT_THAT(WriteFileAtomically(path_, new_bytes_, sys), IsOk());
  EXPECT_THAT(ReadWholeFile(path_), IsOkAndHolds(new_bytes_));
}

// --- Real kernel failures, no seam (in a child process: they change process-wide state). ---

// Exit codes of the children: 0 the expected errno, 1 the write succeeded, 2 another errno,
// 3 the set-up failed.
int ExitCodeFor(const Result<void, SysError>& r, int expected_errno) {
  if (r.has_value())
    return 1;
  return r.error().err == expected_errno ? 0 : 2;
}

int WriteUnderFileSizeLimit(const std::string& path, std::span<const uint8_t> bytes) {
  ::signal(SIGXFSZ, SIG_IGN);
  rlimit lim{};
  lim.rlim_cur = 100;
  lim.rlim_max = RLIM_INFINITY;
  if (::setrlimit(RLIMIT_FSIZE, &lim) != 0)
    return 3;
  return ExitCodeFor(WriteFileAtomically(path, bytes), EFBIG);
}

int WriteAsNobody(const std::string& path, std::span<const uint8_t> bytes) {
  if (::geteuid() == 0 && (::setgid(65534) != 0 || ::setuid(65534) != 0))
    return 3;
  return ExitCodeFor(WriteFileAtomically(path, bytes), EACCES);
}

// RLIMIT_FSIZE makes the kernel itself cut the write short at the limit and fail the next
// one with EFBIG (root is not exempt): the path a full disk takes, short write included.
TEST_F(AtomicFileTest, Real_FileSizeLimit_ShortWriteThenEfbig_OldFileUntouched) {
  WriteOld();
  EXPECT_EXIT(
      std::_Exit(WriteUnderFileSizeLimit(path_, new_bytes_)), ::testing::ExitedWithCode(0), "");
  ExpectOldFileOnly();
}

// A state directory the daemon's user may not write to. As root chmod alone does not stop the
// write, so the child drops to nobody (65534) first.
TEST_F(AtomicFileTest, Real_DirectoryNotWritable_FailsEaccesOldFileUntouched) {
  WriteOld();
  ASSERT_EQ(::chmod(dir_.c_str(), 0555), 0);
  EXPECT_EXIT(std::_Exit(WriteAsNobody(path_, new_bytes_)), ::testing::ExitedWithCode(0), "");
  ExpectOldFileOnly();
}

}  // namespace
}  // namespace tvs::gateway
