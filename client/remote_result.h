// The client's plain-C++ view of the API's messages, so that only two translation units include
// the generated gRPC code.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace cpfloc::client {

// What a LocalizeRequest carries besides the features.
struct RequestSettings {
  std::string model;          // required
  std::string model_version;  // empty: the version being served
  std::string focal_mode;     // empty: the server's setting; else auto | known | unknown
  bool return_inliers = false;
  std::optional<uint32_t> min_inliers;
  std::optional<uint64_t> ransac_seed;
  // Unknown focal: a focal prior (pixels, relative 1-sigma; both or neither) and a focal range.
  std::optional<double> focal_prior_px;
  std::optional<double> focal_prior_relative_sigma;
  std::optional<double> min_focal_px;
  std::optional<double> max_focal_px;
  // LocalizeStream (issue 15): the frame's capture time (0: the server's arrival time) and
  // whether the server should forget the stream's last pose before this frame.
  double timestamp_s = 0.0;
  bool reset_stream_prior = false;
};

// A LocalizeResponse, plus the client's own measurements.
struct RemoteResult {
  std::string request_id;
  bool success = false;
  std::string failure_reason;
  Eigen::Quaterniond cam_from_world_rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d cam_from_world_translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d camera_center = Eigen::Vector3d::Zero();
  double focal_length = 0.0;
  // 1-sigma uncertainties from the server's refinement (0: not estimated): of the focal (px)
  // and of the camera centre along the optical axis (m); large = depth-ambiguous pose.
  double focal_stddev_px = 0.0;
  double depth_stddev_m = 0.0;
  uint32_t num_inliers = 0;
  std::vector<uint32_t> inlier_keypoint_indices;
  std::vector<uint32_t> inlier_point_ids;
  nlohmann::json diagnostics = nlohmann::json::object();  // field names as in the .proto
  std::string model;
  std::string model_version;
  double server_queue_wait_ms = 0.0;
  double server_compute_ms = 0.0;
  double server_total_ms = 0.0;
  // Client side: round trip of the answering attempt, and how many attempts it took.
  double latency_ms = 0.0;
  uint32_t attempts = 1;
};

// A hosted model as GetModelStatus / ListModels report it.
struct ModelInfo {
  std::string name;
  std::string version;
  std::string state;  // READY, LOADING, UNLOADING, FAILED, UNSPECIFIED
  std::string path;
  uint64_t file_bytes = 0;
  uint32_t num_points = 0;
  uint32_t num_images = 0;
  uint32_t num_words = 0;
  uint64_t num_entries = 0;
  double load_ms = 0.0;
  std::string error;
  uint64_t requests_in_flight = 0;
};

// JSON of a result: pose, inliers, diagnostics, timings (the shape `localize --json` prints).
nlohmann::json RemoteResultToJson(const RemoteResult& result);
nlohmann::json ModelInfoToJson(const ModelInfo& info);

}  // namespace cpfloc::client
