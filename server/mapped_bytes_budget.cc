#include "server/mapped_bytes_budget.h"

namespace cpfloc::server {

MappedBytesBudget::Reservation::~Reservation() { budget_->Release(bytes_); }

std::shared_ptr<MappedBytesBudget> MappedBytesBudget::Create(uint64_t limit_bytes) {
  return std::shared_ptr<MappedBytesBudget>(new MappedBytesBudget(limit_bytes));
}

StatusOr<std::unique_ptr<MappedBytesBudget::Reservation>> MappedBytesBudget::Reserve(
    uint64_t bytes, const std::string& what) {
  std::lock_guard lock(mutex_);
  if (bytes > limit_ || used_ > limit_ - bytes) {
    return ResourceExhaustedError(what + " has " + std::to_string(bytes) + " bytes; with the " +
                                  std::to_string(used_) +
                                  " bytes of models mapped now that exceeds the limit "
                                  "(limits.max_mapped_bytes) of " +
                                  std::to_string(limit_) + " bytes");
  }
  used_ += bytes;
  return std::make_unique<Reservation>(shared_from_this(), bytes);
}

uint64_t MappedBytesBudget::used() const {
  std::lock_guard lock(mutex_);
  return used_;
}

void MappedBytesBudget::Release(uint64_t bytes) {
  std::lock_guard lock(mutex_);
  used_ -= bytes;
}

}  // namespace cpfloc::server
