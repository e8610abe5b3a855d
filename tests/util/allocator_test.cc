#include "util/allocator.h"

#include <gtest/gtest.h>

#include <malloc.h>

#include <cstdlib>
#include <cstring>

namespace cpfloc {
namespace {

TEST(RetainFreedMemory, ZeroKeepsTheDefaultsAndTooMuchIsRefused) {
  EXPECT_TRUE(RetainFreedMemory(0).ok());
  const Status too_much = RetainFreedMemory(size_t{2} << 30);
  EXPECT_EQ(too_much.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(too_much.message().find("2147483648"), std::string::npos) << too_much.message();
}

TEST(RetainFreedMemory, LargeBlocksComeFromTheHeapAndStayAfterFree) {
  if (!UsesGlibcHeap()) GTEST_SKIP() << "a sanitizer (or the C library) replaces glibc's malloc: its thresholds do not apply";
  ASSERT_TRUE(RetainFreedMemory(size_t{64} << 20).ok());
  constexpr size_t kBlock = size_t{1} << 20;  // a request's size; glibc's default would mmap it
  const struct mallinfo2 before = mallinfo2();
  auto* block = static_cast<char*>(std::malloc(kBlock));
  ASSERT_NE(block, nullptr);
  std::memset(block, 1, kBlock);
  const struct mallinfo2 allocated = mallinfo2();
  EXPECT_EQ(allocated.hblkhd, before.hblkhd) << "the block was mmapped";
  std::free(block);
  const struct mallinfo2 freed = mallinfo2();
  EXPECT_GE(freed.fordblks, kBlock) << "the freed block went back to the kernel";
}

TEST(CurrentHeapUsage, SeparatesBytesInUseFromFreedBytesKept) {
  if (!UsesGlibcHeap()) {
    EXPECT_FALSE(CurrentHeapUsage().available);
    GTEST_SKIP() << "a sanitizer (or the C library) replaces glibc's malloc: no mallinfo2 heap to report";
  }
  ASSERT_TRUE(RetainFreedMemory(size_t{64} << 20).ok());  // the freed block stays in the heap
  constexpr size_t kBlock = size_t{4} << 20;
  const HeapUsage before = CurrentHeapUsage();
  ASSERT_TRUE(before.available);
  auto* block = static_cast<char*>(std::malloc(kBlock));
  ASSERT_NE(block, nullptr);
  std::memset(block, 1, kBlock);
  const HeapUsage allocated = CurrentHeapUsage();
  EXPECT_GE(allocated.in_use_bytes, before.in_use_bytes + kBlock);
  std::free(block);
  const HeapUsage freed = CurrentHeapUsage();
  EXPECT_LE(freed.in_use_bytes + kBlock, allocated.in_use_bytes) << "free did not lower in_use";
  EXPECT_GE(freed.retained_bytes, kBlock) << "the kept block is not counted as retained";
}

}  // namespace
}  // namespace cpfloc
