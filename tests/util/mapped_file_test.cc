#include "util/mapped_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "test_support/datasets.h"

namespace cpfloc {
namespace {

TEST(MappedFileTest, MapsContentsAndReportsErrors) {
  const std::string dir = testing::MakeTempDir("cpfloc-mapped");
  const std::string path = dir + "/f.bin";
  { std::ofstream(path, std::ios::binary) << "hello world"; }
  auto file = MappedFile::Open(path);
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  ASSERT_EQ((*file)->size(), 11u);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>((*file)->data()), 11), "hello world");

  EXPECT_EQ(MappedFile::Open(dir + "/missing").status().code(), StatusCode::kNotFound);
  { std::ofstream(dir + "/empty", std::ios::binary); }
  const auto empty = MappedFile::Open(dir + "/empty");
  EXPECT_EQ(empty.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(empty.status().message().find("empty"), std::string::npos);
  EXPECT_FALSE(MappedFile::Open(dir).ok());  // a directory
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cpfloc
