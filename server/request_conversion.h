// LocalizeRequest -> a validated query + options, and LocalizationResult -> LocalizeResponse.
// Every check names the request field and its limit (INVALID_ARGUMENT).
#pragma once

#include <cstdint>
#include <vector>

#include "cpfloc/v1/localization.pb.h"
#include "pipeline/localization_result.h"
#include "pipeline/localizer_options.h"
#include "pipeline/query.h"
#include "util/status.h"

namespace cpfloc::server {

struct RequestLimits {
  uint32_t max_features = 20000;
  uint32_t max_image_dimension = 20000;
};

// A request's query, viewing the request's arrays where it can; keep the request alive.
struct ConvertedRequest {
  std::vector<float> keypoint_storage;  // only for the bytes form (alignment)
  QueryIntrinsics intrinsics;
  LocationPrior prior;  // the request's, or a stream's (query.prior points here when set)
  QueryView query;
  LocalizerOptions options;
};

// `base` is the serving model's localizer options; the request's overrides are applied on top.
Status ConvertRequest(const v1::LocalizeRequest& request, const LocalizerOptions& base,
                      const RequestLimits& limits, ConvertedRequest* out);

// The request's prior message as a validated LocationPrior (InvalidArgument naming the field).
StatusOr<LocationPrior> ConvertPrior(const v1::PosePrior& prior);

void FillResponse(const LocalizationResult& result, bool return_inliers,
                  v1::LocalizeResponse* response);

}  // namespace cpfloc::server
