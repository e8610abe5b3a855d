// Query <-> protobuf messages of cpfloc.v1. Includes the generated (non-gRPC) message header.
#pragma once

#include <string>

#include "client/remote_result.h"
#include "cpfloc/v1/localization.pb.h"
#include "pipeline/query.h"
#include "util/status.h"

namespace cpfloc::client {

// Keypoints go as little-endian float32 bytes (keypoints_f32), descriptors as they are.
// InvalidArgument when the query has no model name, no features, mismatched arrays or an
// intrinsics model the API does not know (the server checks the rest).
StatusOr<v1::LocalizeRequest> MakeLocalizeRequest(const QueryView& query, const RequestSettings& settings,
                                                  const std::string& request_id);

RemoteResult FromLocalizeResponse(const v1::LocalizeResponse& response);
ModelInfo FromModelStatus(const v1::ModelStatus& status);

}  // namespace cpfloc::client
