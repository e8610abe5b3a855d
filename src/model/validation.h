// The checks that make a model safe to use without further checks on the request path. The
// writer runs them on a ModelContent before writing; the loader runs the same array checks on
// the mapped sections, once, at open.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>

#include "model/content_views.h"
#include "model/model_content.h"
#include "util/status.h"

namespace cpfloc {

// Names an array (a ModelContent field name such as "entry_point_ids", or a scalar such as
// "num_words") for messages. The writer says the field; the loader says the section holding it.
using ArrayLabel = std::function<std::string(std::string_view field)>;

// Everything a ModelContent must satisfy to be written; the first problem found is returned,
// naming the array, the index and the limit. Thorough rather than fast (one pass per array).
Status ValidateModelContent(const ModelContent& content);

// Sizes, offsets arrays (start at 0, non-decreasing, end at the array they index), ids in
// range (entry point ids < num_points, image ids < num_images) and finite floats.
Status ValidateModelViews(const ModelViews& views, const ArrayLabel& label);

// One image: non-empty UTF-8 name, camera index < num_cameras, finite pose.
Status ValidateImageFields(uint32_t index, std::string_view name, uint32_t camera_index,
                           uint32_t num_cameras, const double* rotation,
                           const double* translation, const std::string& label);

// One camera: known COLMAP model id, the number of parameters that model takes, finite
// parameters, non-zero size.
Status ValidateCamera(uint32_t index, const ModelCameraInfo& camera, const std::string& label);

// Number of parameters of a COLMAP camera model, or -1 for an unknown model id.
int CameraModelNumParams(int32_t model_id);

// Valid UTF-8 holding one JSON object.
Status ValidateMetadataJson(std::string_view json, const std::string& label);

}  // namespace cpfloc
