#include "cpfloc/transport.h"

#include <grpc/grpc.h>

#include <algorithm>
#include <climits>

namespace cpfloc::transport {
namespace {

int ClampToInt(size_t bytes) { return static_cast<int>(std::min<size_t>(bytes, INT_MAX)); }

}  // namespace

void ApplyServerSettings(grpc::ServerBuilder* builder, size_t max_message_bytes) {
  builder->SetMaxReceiveMessageSize(ClampToInt(max_message_bytes));
  builder->SetMaxSendMessageSize(ClampToInt(max_message_bytes));
  builder->AddChannelArgument(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, kStreamWindowBytes);
}

void ApplyClientSettings(grpc::ChannelArguments* args, size_t max_receive_bytes) {
  args->SetMaxReceiveMessageSize(ClampToInt(max_receive_bytes));
  args->SetMaxSendMessageSize(-1);
  args->SetInt(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, kStreamWindowBytes);
}

}  // namespace cpfloc::transport
