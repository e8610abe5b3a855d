#include "client/remote_result.h"

namespace cpfloc::client {

nlohmann::json RemoteResultToJson(const RemoteResult& r) {
  nlohmann::json j;
  j["request_id"] = r.request_id;
  j["success"] = r.success;
  if (!r.success) j["failure_reason"] = r.failure_reason;
  if (r.success) {
    const auto& q = r.cam_from_world_rotation;
    const auto& t = r.cam_from_world_translation;
    j["cam_from_world"] = {{"qw", q.w()}, {"qx", q.x()}, {"qy", q.y()}, {"qz", q.z()},
                           {"tx", t.x()}, {"ty", t.y()}, {"tz", t.z()}};
    j["camera_center"] = {r.camera_center.x(), r.camera_center.y(), r.camera_center.z()};
    j["focal_length"] = r.focal_length;
    j["focal_stddev_px"] = r.focal_stddev_px;
    j["depth_stddev_m"] = r.depth_stddev_m;
  }
  j["num_inliers"] = r.num_inliers;
  if (!r.inlier_keypoint_indices.empty()) {
    j["inlier_keypoint_indices"] = r.inlier_keypoint_indices;
    j["inlier_point_ids"] = r.inlier_point_ids;
  }
  j["diagnostics"] = r.diagnostics;
  j["model"] = r.model;
  j["model_version"] = r.model_version;
  j["server_timings_ms"] = {{"queue_wait", r.server_queue_wait_ms},
                            {"compute", r.server_compute_ms},
                            {"total", r.server_total_ms}};
  j["client_latency_ms"] = r.latency_ms;
  j["attempts"] = r.attempts;
  return j;
}

nlohmann::json ModelInfoToJson(const ModelInfo& m) {
  return {{"name", m.name},
          {"version", m.version},
          {"state", m.state},
          {"path", m.path},
          {"file_bytes", m.file_bytes},
          {"num_points", m.num_points},
          {"num_images", m.num_images},
          {"num_words", m.num_words},
          {"num_entries", m.num_entries},
          {"load_ms", m.load_ms},
          {"error", m.error},
          {"requests_in_flight", m.requests_in_flight}};
}

}  // namespace cpfloc::client
