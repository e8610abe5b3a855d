// The process's open-file limit: raised to its hard limit at start (a busy server holds two
// descriptors per connection), and the connection cap that leaves room below it.
#pragma once

#include <cstddef>

namespace cpfloc::server {

// Raises RLIMIT_NOFILE's soft limit to the hard limit; returns the soft limit now in force.
size_t RaiseOpenFileLimit();

// max_connections: 0 = automatic: half of what the limit leaves after a reserve (a quarter, at
// least 64) for the model files, metrics scrapes, the admin calls and gRPC's own descriptors,
// since each connection holds two descriptors; at least 16.
size_t AutomaticMaxConnections(size_t open_file_limit);

}  // namespace cpfloc::server
