#include "sddpg/base/file_util.h"

#include <filesystem>
#include <fstream>

#include <sys/stat.h>

#include <gtest/gtest.h>

#include "test_util.h"

namespace sddpg {
namespace {

TEST(FileUtilTest, WriteThenReadRoundTrips) {
  const std::string dir = testing::TestTempDir();
  const std::string path = dir + "/out.bin";
  const std::vector<std::uint8_t> data = {0, 1, 2, 255, 10, 13};
  ASSERT_TRUE(WriteFileAtomically(path, data).ok());
  auto read = ReadFileBytes(path);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  EXPECT_EQ(*read, data);
  // No temporary file is left next to the output.
  int entries = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    (void)entry;
    ++entries;
  }
  EXPECT_EQ(entries, 1);
}

TEST(FileUtilTest, MissingFileIsNotFound) {
  auto read = ReadFileBytes(testing::TestTempDir() + "/absent.p");
  EXPECT_EQ(read.status().code(), StatusCode::kNotFound);
  EXPECT_NE(read.status().message().find("absent.p"), std::string::npos);
}

TEST(FileUtilTest, DirectoryIsRefused) {
  const std::string dir = testing::TestTempDir();
  auto read = ReadFileBytes(dir);
  EXPECT_EQ(read.status().code(), StatusCode::kInvalidArgument);
}

TEST(FileUtilTest, SizeLimitIsEnforced) {
  const std::string path = testing::TestTempDir() + "/big.bin";
  ASSERT_TRUE(WriteFileAtomically(path, std::string(1000, 'x')).ok());
  auto read = ReadFileBytes(path, 999);
  EXPECT_EQ(read.status().code(), StatusCode::kResourceExhausted);
  EXPECT_TRUE(ReadFileBytes(path, 1000).ok());
}

TEST(FileUtilTest, UnwritableDirectoryLeavesNothing) {
  const std::string path = testing::TestTempDir() + "/no/such/dir/out.lnet";
  const Status s = WriteFileAtomically(path, std::string("data"));
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("out.lnet"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(FileUtilTest, RefusesToReplaceADevicePipeOrDirectory) {
  const std::string dir = testing::TestTempDir();
  const std::string fifo = dir + "/pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const Status s = WriteFileAtomically(fifo, std::string("data"));
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("not a regular file"), std::string::npos) << s.message();
  EXPECT_TRUE(std::filesystem::is_fifo(fifo));
  const Status d = WriteFileAtomically(dir, std::string("data"));
  EXPECT_EQ(d.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(std::filesystem::is_directory(dir));
}

TEST(FileUtilTest, ReplacesAnExistingFileWhole) {
  const std::string path = testing::TestTempDir() + "/out.txt";
  ASSERT_TRUE(WriteFileAtomically(path, std::string("a much longer first version")).ok());
  ASSERT_TRUE(WriteFileAtomically(path, std::string("short")).ok());
  auto read = ReadFileBytes(path);
  ASSERT_TRUE(read.ok());
  EXPECT_EQ(std::string(read->begin(), read->end()), "short");
}

}  // namespace
}  // namespace sddpg
