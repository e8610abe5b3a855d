// A unary call taken as bytes and handled with typed messages. gRPC's generated code parses a
// request with protobuf's unbounded parse, which reserves what a field declares (up to 50 MB)
// before checking that the bytes arrived (server/request_parsing.h); these calls parse their
// bytes bounded instead, answer bytes that are not the request with INVALID_ARGUMENT naming the
// message, and serialize the response when the handler succeeds.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <utility>

#include <grpcpp/grpcpp.h>
#include <grpcpp/support/byte_buffer.h>

#include "server/grpc_status.h"
#include "server/request_parsing.h"
#include "util/status.h"

namespace cpfloc::server {

// The request and the response of one call, alive until it finishes.
template <typename Request, typename Response>
struct RawUnaryCall {
  Request request;
  Response response;
};

// INVALID_ARGUMENT for bytes that are not a `Request` of `call`.
template <typename Request>
Status ParseRawRequest(const grpc::ByteBuffer& bytes, std::string_view call, Request* request) {
  if (ParseBoundedMessage(bytes, request)) return Status::Ok();
  return InvalidArgumentError("cannot parse " + request->GetTypeName() + " from the " +
                              std::string(call) + " request (" + std::to_string(bytes.Length()) +
                              " bytes)");
}

// The status the call finishes with: `status`, or the serialization's failure; `response` is
// written only for an OK call.
template <typename Response>
grpc::Status FinishStatus(const Status& status, const Response& response, grpc::ByteBuffer* out) {
  if (!status.ok()) return ToGrpcStatus(status);
  bool own_buffer = false;
  return grpc::SerializationTraits<Response>::Serialize(response, out, &own_buffer);
}

// Parses the request, runs handler(const Request&, Response*) -> Status on the calling thread
// and finishes the call.
template <typename Request, typename Response, typename Handler>
grpc::ServerUnaryReactor* HandleRawUnary(grpc::CallbackServerContext* context,
                                         const grpc::ByteBuffer* request_bytes,
                                         grpc::ByteBuffer* response_bytes, std::string_view call,
                                         Handler&& handler) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  RawUnaryCall<Request, Response> typed;
  Status status = ParseRawRequest(*request_bytes, call, &typed.request);
  if (status.ok()) status = handler(typed.request, &typed.response);
  reactor->Finish(FinishStatus(status, typed.response, response_bytes));
  return reactor;
}

}  // namespace cpfloc::server
