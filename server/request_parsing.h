// Request bytes -> LocalizeRequest, bounded by the bytes that arrived.
#pragma once

#include <grpcpp/support/byte_buffer.h>

#include "cpfloc/v1/localization.pb.h"

namespace cpfloc::server {

// False when `bytes` are not one LocalizeRequest. The parse knows the message's length, so a
// field that declares more bytes than arrived fails at once. An unbounded parse (gRPC's default,
// ParseFromZeroCopyStream) reserves what a bytes field declares, up to protobuf's 50 MB "safe"
// size: a 69-byte garbage request made the server allocate 20-50 MB (docs/RELIABILITY.md, Soak).
bool ParseLocalizeRequest(const grpc::ByteBuffer& bytes, v1::LocalizeRequest* request);

// The same bounded parse for any request message (the model-status and admin calls, which take
// their bytes raw for this reason: server/raw_unary.h).
bool ParseBoundedMessage(const grpc::ByteBuffer& bytes, google::protobuf::MessageLite* message);

}  // namespace cpfloc::server
