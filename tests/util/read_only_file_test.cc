#include "util/read_only_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "test_support/datasets.h"
#include "util/mapped_file.h"

namespace cpfloc {
namespace {

TEST(ReadOnlyFile, KindAndSizeComeFromTheDescriptor) {
  const std::string dir = testing::MakeTempDir("cpfloc-read-only-file");
  { std::ofstream(dir + "/f.bin", std::ios::binary) << "0123456789"; }
  auto file = ReadOnlyFile::Open(dir + "/f.bin", "f.bin");
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  EXPECT_TRUE(file->is_regular());
  EXPECT_EQ(file->size(), 10u);
  EXPECT_STREQ(file->kind(), "a regular file");
  EXPECT_EQ(file->OpenedPath(), std::filesystem::canonical(dir + "/f.bin").string());
  EXPECT_GT(file->modification_time_ns(), 0);

  auto folder = ReadOnlyFile::Open(dir, "dir");
  ASSERT_TRUE(folder.ok());
  EXPECT_STREQ(folder->kind(), "a directory");

  // A FIFO without a writer: the open returns at once (O_NONBLOCK; a blocking open would hang
  // this test) and mapping refuses it.
  ASSERT_EQ(::mkfifo((dir + "/fifo").c_str(), 0600), 0);
  auto fifo = ReadOnlyFile::Open(dir + "/fifo", "fifo");
  ASSERT_TRUE(fifo.ok()) << fifo.status().ToString();
  EXPECT_STREQ(fifo->kind(), "a FIFO");
  const auto mapped = MappedFile::Map(std::move(fifo).value());
  EXPECT_EQ(mapped.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(mapped.status().message().find("'fifo' is a FIFO, not a regular file"), std::string::npos)
      << mapped.status().message();

  // A symlink as the last component, when symlinks are refused.
  std::filesystem::create_symlink(dir + "/f.bin", dir + "/link");
  EXPECT_TRUE(ReadOnlyFile::Open(dir + "/link", "link").ok());
  EXPECT_EQ(ReadOnlyFile::Open(dir + "/link", "link", {.follow_symlinks = false}).status().code(),
            StatusCode::kPermissionDenied);
  EXPECT_EQ(ReadOnlyFile::Open(dir + "/missing", "missing").status().code(), StatusCode::kNotFound);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cpfloc
