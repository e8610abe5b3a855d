#include "server/heap_trimmer.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

#include "server/server_metrics.h"
#include "util/allocator.h"

namespace cpfloc::server {
namespace {

constexpr size_t kThreads = 4;
constexpr size_t kBlocksPerThread = 16;
constexpr size_t kBlock = size_t{1} << 20;  // a request buffer's size
constexpr uint64_t kBurst = kThreads * kBlocksPerThread * kBlock;

// Each of kThreads threads allocates and touches kBlocksPerThread request-sized blocks, then
// frees them (with the server's retention they stay in the heap).
void FreedBurstOnSeveralThreads() {
  std::vector<std::thread> threads;
  for (size_t t = 0; t < kThreads; ++t) {
    threads.emplace_back([] {
      std::vector<char*> blocks;
      for (size_t i = 0; i < kBlocksPerThread; ++i) {
        blocks.push_back(static_cast<char*>(std::malloc(kBlock)));
        std::memset(blocks.back(), 1, kBlock);
      }
      for (char* block : blocks) std::free(block);
    });
  }
  for (std::thread& thread : threads) thread.join();
}

// Starts a trimmer every 20 ms and waits (bounded) for its first trim; the resident bytes then.
uint64_t ResidentAfterOneTrim() {
  HeapTrimmer trimmer(std::chrono::milliseconds(20));
  for (int i = 0; i < 500 && trimmer.trims() == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  if (trimmer.trims() == 0) {
    std::fprintf(stderr, "the trimmer never ran\n");
    std::exit(2);
  }
  return ResidentSetBytes();
}

// The burst runs in a fresh process (a death test re-executes the binary): arenas that earlier
// tests' threads made would otherwise stay whatever the limit.
void BurstThenTrim(size_t arenas, bool expect_returned) {
  if (!RetainFreedMemory(size_t{256} << 20).ok() || !LimitHeapArenas(arenas).ok()) std::exit(3);
  const uint64_t before = ResidentSetBytes();
  FreedBurstOnSeveralThreads();
  const uint64_t kept = ResidentSetBytes();
  if (kept < before + kBurst / 2) {
    std::fprintf(stderr, "the freed burst was not kept: %llu -> %llu bytes\n",
                 static_cast<unsigned long long>(before), static_cast<unsigned long long>(kept));
    std::exit(4);
  }
  const uint64_t after = ResidentAfterOneTrim();
  std::fprintf(stderr, "resident %llu -> %llu (burst freed) -> %llu bytes (trimmed)\n",
               static_cast<unsigned long long>(before), static_cast<unsigned long long>(kept),
               static_cast<unsigned long long>(after));
  const bool returned = after < before + kBurst / 8;  // at most 8 of the 64 MB still resident
  std::exit(returned == expect_returned ? 0 : 1);
}

TEST(HeapTrimmer, ArenasOnePerEightWorkers) {
  EXPECT_EQ(HeapArenasForWorkers(1), 1u);
  EXPECT_EQ(HeapArenasForWorkers(7), 1u);
  EXPECT_EQ(HeapArenasForWorkers(8), 2u);
  EXPECT_EQ(HeapArenasForWorkers(256), 33u);
}

TEST(HeapTrimmer, TrimsOnlyAboveTheRetentionBudget) {
  EXPECT_EQ(TrimAboveBytes(0), size_t{1} << 20);
  EXPECT_EQ(TrimAboveBytes(1), size_t{1} << 20);
  EXPECT_EQ(TrimAboveBytes(256), size_t{256} << 20);
  if (!UsesGlibcHeap()) GTEST_SKIP() << "not glibc's heap (a sanitizer's allocator): nothing to trim";
  // A test process keeps far less than 64 GB of freed heap: a trimmer with that budget never
  // trims, however often it looks.
  HeapTrimmer trimmer(std::chrono::milliseconds(5), size_t{64} << 30);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(trimmer.trims(), 0u);
}

TEST(HeapTrimmerDeathTest, ReturnsMemoryFreedOnSeveralThreadsWithTheServersArenas) {
  if (!UsesGlibcHeap()) GTEST_SKIP() << "not glibc's heap (a sanitizer's allocator): nothing to trim";
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(BurstThenTrim(HeapArenasForWorkers(2), true), testing::ExitedWithCode(0), "trimmed");
}

// Why the server caps the arenas: glibc's malloc_trim does not return the tops of per-thread
// arenas, so with its default arenas most of the burst stays resident after a trim.
TEST(HeapTrimmerDeathTest, PerThreadArenasKeepTheirMemoryAfterATrim) {
  if (!UsesGlibcHeap()) GTEST_SKIP() << "not glibc's heap (a sanitizer's allocator): nothing to trim";
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(BurstThenTrim(0, false), testing::ExitedWithCode(0), "trimmed");
}

}  // namespace
}  // namespace cpfloc::server
