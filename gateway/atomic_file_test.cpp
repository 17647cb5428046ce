#include "gateway/atomic_file.h"

#include <dirent.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <string>

#include "protocol/result_matchers.h"

namespace tvs::gateway {
namespace {

using ::testing::ElementsAre;
using ::tvs::testing::IsOk;
using ::tvs::testing::IsOkAndHolds;

class AtomicFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/tvs-atomic-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { std::system(("rm -rf " + dir_).c_str()); }
  int FilesInDir() const {
    int n = 0;
    DIR* d = ::opendir(dir_.c_str());
    while (dirent* e = ::readdir(d)) {
      if (e->d_name[0] != '.')
        ++n;
    }
    ::closedir(d);
    return n;
  }
  std::string dir_;
};

TEST_F(AtomicFileTest, Write_ThenRead_GivesSameBytes) {
  const std::string path = dir_ + "/params.bin";
  const uint8_t bytes[] = {1, 2, 3, 0xFF};
  ASSERT_THAT(WriteFileAtomically(path, bytes), IsOk());
  EXPECT_THAT(ReadWholeFile(path), IsOkAndHolds(ElementsAre(1, 2, 3, 0xFF)));
  EXPECT_EQ(FilesInDir(), 1);  // no temporary left behind
}

TEST_F(AtomicFileTest, Replace_KeepsOnlyNewContent) {
  const std::string path = dir_ + "/params.bin";
  const uint8_t old_bytes[] = {9, 9, 9, 9, 9, 9};
  const uint8_t new_bytes[] = {7};
  ASSERT_THAT(WriteFileAtomically(path, old_bytes), IsOk());
  ASSERT_THAT(WriteFileAtomically(path, new_bytes), IsOk());
  EXPECT_THAT(ReadWholeFile(path), IsOkAndHolds(ElementsAre(7)));
}

TEST_F(AtomicFileTest, UnwritableDirectory_FailsAndKeepsOldFile) {
  const std::string path = dir_ + "/params.bin";
  const uint8_t old_bytes[] = {5};
  ASSERT_THAT(WriteFileAtomically(path, old_bytes), IsOk());
  const uint8_t new_bytes[] = {6};
  // A target whose directory does not exist cannot be created.
  auto r = WriteFileAtomically(dir_ + "/missing/params.bin", new_bytes);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, ENOENT);
  EXPECT_THAT(ReadWholeFile(path), IsOkAndHolds(ElementsAre(5)));
}

TEST_F(AtomicFileTest, MissingFile_IsEnoent) {
  auto r = ReadWholeFile(dir_ + "/nothing");
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().err, ENOENT);
}

}  // namespace
}  // namespace tvs::gateway
