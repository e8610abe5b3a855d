#include "server/client_in_flight_limiter.h"

#include "util/untrusted_text.h"

namespace cpfloc::server {

std::shared_ptr<ClientInFlightLimiter> ClientInFlightLimiter::Create(uint32_t max_per_client) {
  return std::shared_ptr<ClientInFlightLimiter>(new ClientInFlightLimiter(max_per_client));
}

StatusOr<ClientInFlightLimiter::Ticket> ClientInFlightLimiter::Admit(const std::string& client_key,
                                                                     const std::string& client_name) {
  if (max_per_client_ == 0) return Ticket(nullptr, [](void*) {});
  {
    std::lock_guard lock(mutex_);
    uint32_t& count = in_flight_[client_key];
    if (count >= max_per_client_) {
      return ResourceExhaustedError("client '" + EchoUntrusted(client_name) + "' has " +
                                    std::to_string(count) +
                                    " requests in flight; the limit per client "
                                    "(auth.max_in_flight_per_client) is " +
                                    std::to_string(max_per_client_) + "; retry later");
    }
    ++count;
  }
  std::shared_ptr<ClientInFlightLimiter> self = shared_from_this();
  return Ticket(nullptr, [self, client_key](void*) { self->Release(client_key); });
}

uint32_t ClientInFlightLimiter::in_flight(const std::string& client_key) const {
  std::lock_guard lock(mutex_);
  const auto it = in_flight_.find(client_key);
  return it == in_flight_.end() ? 0 : it->second;
}

void ClientInFlightLimiter::Release(const std::string& client_key) {
  std::lock_guard lock(mutex_);
  const auto it = in_flight_.find(client_key);
  if (it != in_flight_.end() && --it->second == 0) in_flight_.erase(it);
}

}  // namespace cpfloc::server
