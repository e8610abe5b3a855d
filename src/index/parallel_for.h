// A minimal fork-join loop: tasks [0, num_tasks) handed out in order to `num_threads` threads.
// Results must not depend on which thread runs a task (callers reduce per-thread state exactly).
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <thread>
#include <vector>

namespace cpfloc::index_internal {

// Resolves a thread-count option: <= 0 means the hardware concurrency.
inline int ResolveThreads(int num_threads) {
  if (num_threads > 0) return num_threads;
  return std::max(1u, std::thread::hardware_concurrency());
}

// f(task, thread_index) for every task; thread_index < min(num_threads, num_tasks).
template <typename F>
void ParallelFor(size_t num_tasks, int num_threads, F&& f) {
  const int threads = static_cast<int>(std::min<size_t>(std::max(1, num_threads), num_tasks));
  if (threads <= 1) {
    for (size_t t = 0; t < num_tasks; ++t) f(t, 0);
    return;
  }
  std::atomic<size_t> next{0};
  auto worker = [&](int thread_index) {
    for (size_t t = next.fetch_add(1); t < num_tasks; t = next.fetch_add(1)) f(t, thread_index);
  };
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  for (int i = 1; i < threads; ++i) pool.emplace_back(worker, i);
  worker(0);
  for (auto& thread : pool) thread.join();
}

}  // namespace cpfloc::index_internal
