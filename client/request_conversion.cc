#include "client/request_conversion.h"

#include <bit>
#include <cstring>

#include "geometry/camera_model.h"
#include "util/descriptor.h"

namespace cpfloc::client {

namespace {

// The Diagnostics message as JSON with the .proto's field names, numbers as numbers (protobuf's
// JSON printer would quote every uint64).
nlohmann::json DiagnosticsToJson(const google::protobuf::Message& message) {
  nlohmann::json json = nlohmann::json::object();
  const auto* descriptor = message.GetDescriptor();
  const auto* reflection = message.GetReflection();
  using Field = google::protobuf::FieldDescriptor;
  for (int i = 0; i < descriptor->field_count(); ++i) {
    const Field* field = descriptor->field(i);
    if (field->is_repeated()) continue;
    switch (field->cpp_type()) {
      case Field::CPPTYPE_UINT64: json[field->name()] = reflection->GetUInt64(message, field); break;
      case Field::CPPTYPE_INT64: json[field->name()] = reflection->GetInt64(message, field); break;
      case Field::CPPTYPE_UINT32: json[field->name()] = reflection->GetUInt32(message, field); break;
      case Field::CPPTYPE_INT32: json[field->name()] = reflection->GetInt32(message, field); break;
      case Field::CPPTYPE_DOUBLE: json[field->name()] = reflection->GetDouble(message, field); break;
      case Field::CPPTYPE_FLOAT: json[field->name()] = reflection->GetFloat(message, field); break;
      case Field::CPPTYPE_BOOL: json[field->name()] = reflection->GetBool(message, field); break;
      case Field::CPPTYPE_STRING: json[field->name()] = reflection->GetString(message, field); break;
      default: break;  // no nested messages or enums in Diagnostics today
    }
  }
  return json;
}

const char* ModelStateName(v1::ModelState state) {
  switch (state) {
    case v1::MODEL_STATE_LOADING: return "LOADING";
    case v1::MODEL_STATE_READY: return "READY";
    case v1::MODEL_STATE_UNLOADING: return "UNLOADING";
    case v1::MODEL_STATE_FAILED: return "FAILED";
    default: return "UNSPECIFIED";
  }
}

}  // namespace

StatusOr<v1::LocalizeRequest> MakeLocalizeRequest(const QueryView& query, const RequestSettings& settings,
                                                  const std::string& request_id) {
  if (settings.model.empty()) return InvalidArgumentError("--model is empty; name a model the server hosts");
  const size_t num_features = query.num_features();
  if (query.keypoints_xy.size() % 2 != 0) {
    return InvalidArgumentError("keypoints hold " + std::to_string(query.keypoints_xy.size()) +
                                " coordinates; must be 2 per keypoint");
  }
  if (num_features == 0) return InvalidArgumentError("the query has no features");
  if (query.descriptors.size() != num_features * kDescriptorDim) {
    return InvalidArgumentError("the query has " + std::to_string(num_features) + " keypoints but " +
                                std::to_string(query.descriptors.size()) + " descriptor bytes (" +
                                std::to_string(kDescriptorDim) + " per keypoint expected)");
  }
  v1::LocalizeRequest request;
  request.set_model(settings.model);
  request.set_model_version(settings.model_version);
  request.set_image_width(query.image_width);
  request.set_image_height(query.image_height);
  if (query.intrinsics != nullptr) {
    const int id = query.intrinsics->colmap_model_id;
    const std::string model_name = CameraModel::ModelName(id);  // the models the API takes
    if (model_name.empty()) {
      return InvalidArgumentError("intrinsics camera model id " + std::to_string(id) +
                                  " is not one the API takes (" + CameraModel::SupportedModelNames() + ")");
    }
    auto* intrinsics = request.mutable_intrinsics();
    intrinsics->set_model(model_name);
    for (double p : query.intrinsics->params) intrinsics->add_params(p);
  }
  if constexpr (std::endian::native == std::endian::little) {
    request.mutable_keypoints_f32()->assign(reinterpret_cast<const char*>(query.keypoints_xy.data()),
                                            query.keypoints_xy.size() * sizeof(float));
  } else {
    for (float v : query.keypoints_xy) request.add_keypoints_xy(v);
  }
  request.mutable_descriptors()->assign(reinterpret_cast<const char*>(query.descriptors.data()),
                                        query.descriptors.size());
  if (!settings.focal_mode.empty()) request.mutable_overrides()->mutable_focal_mode()->set_value(settings.focal_mode);
  if (settings.min_inliers) request.mutable_overrides()->mutable_min_inliers()->set_value(*settings.min_inliers);
  if (settings.ransac_seed) request.mutable_overrides()->mutable_ransac_seed()->set_value(*settings.ransac_seed);
  if (settings.focal_prior_px) request.mutable_overrides()->mutable_focal_prior_px()->set_value(*settings.focal_prior_px);
  if (settings.focal_prior_relative_sigma) {
    request.mutable_overrides()->mutable_focal_prior_relative_sigma()->set_value(*settings.focal_prior_relative_sigma);
  }
  if (settings.min_focal_px) request.mutable_overrides()->mutable_min_focal_px()->set_value(*settings.min_focal_px);
  if (settings.max_focal_px) request.mutable_overrides()->mutable_max_focal_px()->set_value(*settings.max_focal_px);
  if (query.prior != nullptr) {
    const LocationPrior& in = *query.prior;
    v1::PosePrior* prior = request.mutable_prior();
    prior->set_radius_m(in.radius_m);
    if (in.cam_from_world_rotation) {
      const auto& q = *in.cam_from_world_rotation;
      v1::Quaternion* rotation = prior->mutable_cam_from_world_rotation();
      rotation->set_w(q[0]);
      rotation->set_x(q[1]);
      rotation->set_y(q[2]);
      rotation->set_z(q[3]);
    }
    const auto set_vector = [](const std::array<double, 3>& v, v1::Vector3* out) {
      out->set_x(v[0]);
      out->set_y(v[1]);
      out->set_z(v[2]);
    };
    set_vector(in.position, prior->mutable_position());
    if (in.gravity_camera) set_vector(*in.gravity_camera, prior->mutable_gravity_camera());
    if (in.gravity_world) set_vector(*in.gravity_world, prior->mutable_gravity_world());
    prior->set_max_angle_deg(in.max_angle_deg);
  }
  request.set_timestamp_s(settings.timestamp_s);
  request.set_reset_stream_prior(settings.reset_stream_prior);
  request.set_request_id(request_id);
  request.set_return_inliers(settings.return_inliers);
  return request;
}

RemoteResult FromLocalizeResponse(const v1::LocalizeResponse& response) {
  RemoteResult result;
  result.request_id = response.request_id();
  result.success = response.success();
  result.failure_reason = response.failure_reason();
  const auto& q = response.cam_from_world_rotation();
  result.cam_from_world_rotation = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z());
  const auto& t = response.cam_from_world_translation();
  result.cam_from_world_translation = Eigen::Vector3d(t.x(), t.y(), t.z());
  const auto& c = response.camera_center();
  result.camera_center = Eigen::Vector3d(c.x(), c.y(), c.z());
  result.focal_length = response.focal_length();
  result.focal_stddev_px = response.focal_stddev_px();
  result.depth_stddev_m = response.depth_stddev_m();
  result.num_inliers = response.num_inliers();
  result.inlier_keypoint_indices.assign(response.inlier_keypoint_indices().begin(),
                                        response.inlier_keypoint_indices().end());
  result.inlier_point_ids.assign(response.inlier_point_ids().begin(), response.inlier_point_ids().end());
  result.diagnostics = DiagnosticsToJson(response.diagnostics());
  result.model = response.model();
  result.model_version = response.model_version();
  result.server_queue_wait_ms = response.timings().queue_wait_ms();
  result.server_compute_ms = response.timings().compute_ms();
  result.server_total_ms = response.timings().total_ms();
  return result;
}

ModelInfo FromModelStatus(const v1::ModelStatus& status) {
  ModelInfo info;
  info.name = status.name();
  info.version = status.version();
  info.state = ModelStateName(status.state());
  info.path = status.path();
  info.file_bytes = status.file_bytes();
  info.num_points = status.num_points();
  info.num_images = status.num_images();
  info.num_words = status.num_words();
  info.num_entries = status.num_entries();
  info.load_ms = status.load_ms();
  info.error = status.error();
  info.requests_in_flight = status.requests_in_flight();
  return info;
}

}  // namespace cpfloc::client
