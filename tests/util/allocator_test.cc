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
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer replaces glibc's malloc: its thresholds do not apply";
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  GTEST_SKIP() << "AddressSanitizer replaces glibc's malloc: its thresholds do not apply";
#endif
#endif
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

}  // namespace
}  // namespace cpfloc
