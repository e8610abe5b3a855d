#include "cpfloc/transport.h"

#include <grpc/grpc.h>

#include <algorithm>
#include <climits>
#include <fstream>
#include <sstream>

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

StatusOr<std::string> ReadPemFile(const std::string& setting, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError(setting + " '" + path + "' cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  if (text.str().find("-----BEGIN ") == std::string::npos) {
    return InvalidArgumentError(setting + " '" + path + "' is not a PEM file (no -----BEGIN line)");
  }
  return text.str();
}

}  // namespace cpfloc::transport
