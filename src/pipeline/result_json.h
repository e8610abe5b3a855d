// LocalizationResult as JSON (diagnostics files, `--json` outputs).
#pragma once

#include <nlohmann/json.hpp>

#include "pipeline/localization_result.h"

namespace cpfloc {

// include_inliers: also the inlier keypoint indices and point ids (can be long).
nlohmann::json LocalizationResultToJson(const LocalizationResult& result, bool include_inliers);

}  // namespace cpfloc
