#include "server/request_parsing.h"

#include <grpcpp/support/proto_buffer_reader.h>

#include <climits>

namespace cpfloc::server {

bool ParseLocalizeRequest(const grpc::ByteBuffer& bytes, v1::LocalizeRequest* request) {
  return ParseBoundedMessage(bytes, request);
}

bool ParseBoundedMessage(const grpc::ByteBuffer& bytes, google::protobuf::MessageLite* message) {
  const size_t length = bytes.Length();
  if (length > static_cast<size_t>(INT_MAX)) return false;  // protobuf's limit; gRPC's is lower
  // The reader views the call's slices: copying the ByteBuffer copies no bytes.
  grpc::ByteBuffer view(bytes);
  grpc::ProtoBufferReader reader(&view);
  if (!reader.status().ok()) return false;
  return message->ParseFromBoundedZeroCopyStream(&reader, static_cast<int>(length));
}

}  // namespace cpfloc::server
