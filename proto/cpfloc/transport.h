// HTTP/2 settings shared by cpfloc-server and cpfloc-client. A Localize request carries about
// 1 MB (several thousand keypoints with 128-byte descriptors), far more than gRPC's defaults
// are tuned for; both ends use the same settings so that a request needs no flow-control
// round trip and few frames.
#pragma once

#include <grpcpp/server_builder.h>
#include <grpcpp/support/channel_arguments.h>

#include <cstddef>
#include <string>

#include "util/status.h"

namespace cpfloc::transport {

// Per-stream receive window: one whole request fits, so the sender never waits for a
// WINDOW_UPDATE in the middle of one.
inline constexpr int kStreamWindowBytes = 8 << 20;

// Call metadata naming the request's model. A proxy routes on it to a replica that serves the
// model without parsing protobuf (deploy/haproxy/haproxy.cfg); the clients always send it and the
// server refuses a request whose model differs from it (docs/DEPLOY.md).
inline constexpr const char* kModelMetadataKey = "x-cpfloc-model";

void ApplyServerSettings(grpc::ServerBuilder* builder, size_t max_message_bytes);
void ApplyClientSettings(grpc::ChannelArguments* args, size_t max_receive_bytes);

// The text of a PEM file (certificate, key or roots); `setting` names the flag or config key
// in the error: NotFound when the file cannot be read, InvalidArgument when it is not PEM.
StatusOr<std::string> ReadPemFile(const std::string& setting, const std::string& path);

}  // namespace cpfloc::transport
