// What two busy cores of this machine cost each other: a fixed amount of work, timed on the
// thread's CPU clock, once on one thread alone and once on two threads at the same time. ALU work
// (a register-only LCG) shows whether the clock drops when both cores are busy; dependent random
// reads over a buffer (--buffer-mb) show what sharing the caches and the memory path costs. The
// scale-out benchmark (docs/BENCHMARKS.md, "Scale-out", run K) uses it to look for why a
// localization costs more CPU when two run at once.
//
// core_sharing_bench [--reps N] [--buffer-mb MB]
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "util/timer.h"

namespace {

std::atomic<uint64_t> g_sink{0};  // keeps every repetition's result alive

// One repetition of each kind, the result kept so that the loop is not optimised away.
uint64_t AluWork(uint64_t seed) {
  uint64_t x = seed | 1;
  for (int i = 0; i < 20'000'000; ++i) {
    x = x * 6364136223846793005ull + 1442695040888963407ull;
    x ^= x >> 17;
  }
  return x;
}

uint64_t MemoryWork(const std::vector<uint64_t>& buffer, uint64_t seed) {
  const size_t mask = buffer.size() - 1;
  size_t j = seed & mask;
  uint64_t sum = 0;
  for (int i = 0; i < 2'000'000; ++i) {
    j = (buffer[j] + static_cast<size_t>(i)) & mask;  // each read depends on the previous one
    sum += j;
  }
  return sum;
}

// Median CPU ms per repetition of `work` on `threads` threads started together.
template <typename Work>
double MedianCpuMs(int threads, int reps, Work work) {
  std::vector<std::vector<double>> per_thread(threads);
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      for (int r = 0; r < reps; ++r) {
        const double start = cpfloc::ThreadCpuMs();
        const uint64_t result = work(static_cast<uint64_t>(r * 7919 + t));
        per_thread[t].push_back(cpfloc::ThreadCpuMs() - start);
        g_sink.fetch_add(result, std::memory_order_relaxed);
      }
    });
  }
  for (auto& thread : pool) thread.join();
  std::vector<double> all;
  for (const auto& v : per_thread) all.insert(all.end(), v.begin(), v.end());
  std::sort(all.begin(), all.end());
  return all[all.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 30;
  size_t buffer_mb = 64;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--reps") == 0) reps = std::max(1, std::atoi(argv[i + 1]));
    else if (std::strcmp(argv[i], "--buffer-mb") == 0) buffer_mb = std::max(1, std::atoi(argv[i + 1]));
    else return std::fprintf(stderr, "usage: core_sharing_bench [--reps N] [--buffer-mb MB]\n"), 2;
  }
  if (argc % 2 == 0) return std::fprintf(stderr, "usage: core_sharing_bench [--reps N] [--buffer-mb MB]\n"), 2;
  // A power of two of 8-byte words (the index mask), filled with a scrambled permutation source.
  size_t words = size_t{1} << 20;
  while (words * 8 < (buffer_mb << 20)) words <<= 1;
  std::vector<uint64_t> buffer(words);
  for (size_t i = 0; i < words; ++i) buffer[i] = i * 2654435761u;
  const auto alu = [](uint64_t seed) { return AluWork(seed); };
  const auto memory = [&](uint64_t seed) { return MemoryWork(buffer, seed); };
  std::printf("core_sharing_bench: %d repetitions per thread, %zu MiB buffer, %u hardware threads\n", reps,
              words * 8 >> 20, std::thread::hardware_concurrency());
  for (const auto& [name, one, two] :
       {std::tuple{"alu (registers only)", MedianCpuMs(1, reps, alu), MedianCpuMs(2, reps, alu)},
        std::tuple{"dependent random reads", MedianCpuMs(1, reps, memory), MedianCpuMs(2, reps, memory)}}) {
    std::printf("  %-24s 1 thread %8.2f ms, 2 threads at once %8.2f ms of CPU per repetition: x%.3f\n", name,
                one, two, two / one);
  }
  return 0;
}
