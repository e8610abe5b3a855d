#include "server/worker_pool.h"

#include <algorithm>

#include <boost/asio/post.hpp>
#include <boost/asio/thread_pool.hpp>
#include <mutex>

namespace cpfloc::server {

struct WorkerPool::Impl {
  explicit Impl(size_t threads) : pool(threads) {}
  boost::asio::thread_pool pool;
  std::mutex join_mutex;
  bool joined = false;
};

uint32_t IntraQueryThreads(uint32_t cap, size_t threads, size_t running, size_t queue_depth) {
  if (cap <= 1 || queue_depth > 0) return 1;
  const size_t idle = threads > running ? threads - running : 0;  // `running` counts this request
  return static_cast<uint32_t>(std::min<size_t>(cap, 1 + idle));
}

WorkerPool::WorkerPool(size_t threads, size_t queue_limit)
    : impl_(std::make_unique<Impl>(threads < 1 ? 1 : threads)),
      threads_(threads < 1 ? 1 : threads),
      queue_limit_(queue_limit) {}

WorkerPool::~WorkerPool() { Join(); }

bool WorkerPool::TrySubmit(std::function<void()> task) {
  if (stopped_.load()) return false;
  const size_t capacity = threads_ + queue_limit_;
  size_t current = outstanding_.load();
  do {
    if (current >= capacity) return false;
  } while (!outstanding_.compare_exchange_weak(current, current + 1));
  boost::asio::post(impl_->pool, [this, task = std::move(task)] {
    ++running_;
    task();
    --running_;
    --outstanding_;
  });
  return true;
}

void WorkerPool::Join() {
  std::lock_guard lock(impl_->join_mutex);
  stopped_ = true;
  if (impl_->joined) return;
  impl_->pool.join();
  impl_->joined = true;
}

size_t WorkerPool::queue_depth() const {
  const size_t outstanding = outstanding_.load(), running = running_.load();
  return outstanding > running ? outstanding - running : 0;
}

}  // namespace cpfloc::server
