// Per-client fairness (auth.max_in_flight_per_client): how many localization requests one
// client -- one token, one certificate subject or, without credentials, one peer address -- may
// have accepted (queued or running) at once, so that one client cannot fill the queue for
// everybody. Past it that client gets RESOURCE_EXHAUSTED; the others are not affected.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "util/status.h"

namespace cpfloc::server {

class ClientInFlightLimiter : public std::enable_shared_from_this<ClientInFlightLimiter> {
 public:
  // Held while the request is in flight; releases its slot when destroyed.
  using Ticket = std::shared_ptr<void>;

  // 0: no limit.
  static std::shared_ptr<ClientInFlightLimiter> Create(uint32_t max_per_client);

  // A slot for one more request of `client_key`; ResourceExhausted naming `client_name` and
  // the limit when it has max_per_client already.
  StatusOr<Ticket> Admit(const std::string& client_key, const std::string& client_name);
  uint32_t in_flight(const std::string& client_key) const;

 private:
  explicit ClientInFlightLimiter(uint32_t max_per_client) : max_per_client_(max_per_client) {}
  void Release(const std::string& client_key);

  const uint32_t max_per_client_;
  mutable std::mutex mutex_;
  std::map<std::string, uint32_t> in_flight_;  // only clients with requests in flight
};

}  // namespace cpfloc::server
