// The bytes of model files mapped at once (limits.max_mapped_bytes). A version reserves its
// file's size before it is mapped and gives it back when its last user lets go of it, so during
// a reload both versions count, and a version that drains slowly still counts.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "util/status.h"

namespace cpfloc::server {

class MappedBytesBudget : public std::enable_shared_from_this<MappedBytesBudget> {
 public:
  // Returns its bytes when destroyed.
  class Reservation {
   public:
    Reservation(std::shared_ptr<MappedBytesBudget> budget, uint64_t bytes)
        : budget_(std::move(budget)), bytes_(bytes) {}
    ~Reservation();
    Reservation(const Reservation&) = delete;
    Reservation& operator=(const Reservation&) = delete;

   private:
    std::shared_ptr<MappedBytesBudget> budget_;
    uint64_t bytes_;
  };

  static std::shared_ptr<MappedBytesBudget> Create(uint64_t limit_bytes);

  // ResourceExhausted naming `what`, its size, what is mapped now and the limit when `bytes`
  // do not fit.
  StatusOr<std::unique_ptr<Reservation>> Reserve(uint64_t bytes, const std::string& what);
  uint64_t used() const;
  uint64_t limit() const { return limit_; }

 private:
  explicit MappedBytesBudget(uint64_t limit_bytes) : limit_(limit_bytes) {}
  void Release(uint64_t bytes);

  const uint64_t limit_;
  mutable std::mutex mutex_;
  uint64_t used_ = 0;
};

}  // namespace cpfloc::server
