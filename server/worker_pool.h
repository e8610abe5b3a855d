// A fixed pool of worker threads (Boost.Asio thread_pool) with a bounded backlog: a task is
// refused at once, rather than queued without bound, when `threads + queue_limit` tasks are
// already accepted and unfinished. Asio stays inside worker_pool.cc.
#pragma once

#include <atomic>
#include <cstddef>
#include <functional>
#include <memory>

namespace cpfloc::server {

// Threads for one query (LocalizerOptions::intra_query_threads): 1 while requests wait in the
// queue; otherwise this request's worker plus the idle ones, at most `cap`.
uint32_t IntraQueryThreads(uint32_t cap, size_t threads, size_t running, size_t queue_depth);

class WorkerPool {
 public:
  WorkerPool(size_t threads, size_t queue_limit);
  ~WorkerPool();  // Join()s
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // false when the pool is full or stopped; the task is then not run.
  bool TrySubmit(std::function<void()> task);
  // Waits for every accepted task, then stops the threads. Later submissions are refused.
  void Join();

  size_t threads() const { return threads_; }
  size_t queue_limit() const { return queue_limit_; }
  // Accepted tasks no worker has started yet.
  size_t queue_depth() const;
  size_t running() const { return running_.load(); }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  size_t threads_;
  size_t queue_limit_;
  std::atomic<size_t> outstanding_{0};  // accepted, not finished
  std::atomic<size_t> running_{0};
  std::atomic<bool> stopped_{false};
};

}  // namespace cpfloc::server
