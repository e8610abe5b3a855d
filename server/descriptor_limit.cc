#include "server/descriptor_limit.h"

#include <sys/resource.h>

#include <algorithm>

namespace cpfloc::server {

size_t RaiseOpenFileLimit() {
  rlimit limit{};
  if (getrlimit(RLIMIT_NOFILE, &limit) != 0) return 1024;
  if (limit.rlim_cur < limit.rlim_max) {
    rlimit raised = limit;
    raised.rlim_cur = limit.rlim_max;
    if (setrlimit(RLIMIT_NOFILE, &raised) == 0) limit = raised;
  }
  return limit.rlim_cur == RLIM_INFINITY ? size_t{1} << 20 : static_cast<size_t>(limit.rlim_cur);
}

size_t AutomaticMaxConnections(size_t open_file_limit) {
  const size_t reserve = std::max<size_t>(64, open_file_limit / 4);
  // Two descriptors per connection: gRPC's and the listener's duplicate (connection_listener.h).
  return open_file_limit > reserve + 32 ? (open_file_limit - reserve) / 2 : 16;
}

}  // namespace cpfloc::server
