// The one place where cpfloc::Status becomes a grpc::Status (the codes are the same numbers).
#pragma once

#include <grpcpp/support/status.h>

#include "util/status.h"

namespace cpfloc::server {

grpc::Status ToGrpcStatus(const Status& status);

}  // namespace cpfloc::server
