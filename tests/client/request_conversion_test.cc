#include "client/request_conversion.h"

#include <gtest/gtest.h>

#include <cstring>

namespace cpfloc::client {
namespace {

Query SmallQuery(size_t n) {
  Query query;
  query.image_width = 640;
  query.image_height = 480;
  for (size_t i = 0; i < n; ++i) {
    query.keypoints_xy.push_back(10.0f + i);
    query.keypoints_xy.push_back(20.5f + i);
    for (int d = 0; d < 128; ++d) query.descriptors.push_back(static_cast<uint8_t>((i * 7 + d) % 256));
  }
  return query;
}

TEST(RequestConversion, CarriesFeaturesIntrinsicsAndSettings) {
  Query query = SmallQuery(3);
  query.intrinsics = QueryIntrinsics{2, {500.0, 320.0, 240.0, -0.01}};
  RequestSettings settings;
  settings.model = "castle";
  settings.model_version = "7";
  settings.focal_mode = "known";
  settings.min_inliers = 15;
  settings.ransac_seed = 42;
  settings.focal_prior_px = 510.0;
  settings.focal_prior_relative_sigma = 0.05;
  settings.min_focal_px = 300.0;
  settings.max_focal_px = 900.0;
  settings.return_inliers = true;
  auto request = MakeLocalizeRequest(query.view(), settings, "r1");
  ASSERT_TRUE(request.ok()) << request.status().ToString();
  EXPECT_EQ(request->model(), "castle");
  EXPECT_EQ(request->model_version(), "7");
  EXPECT_EQ(request->image_width(), 640u);
  EXPECT_EQ(request->image_height(), 480u);
  EXPECT_EQ(request->request_id(), "r1");
  EXPECT_TRUE(request->return_inliers());
  EXPECT_EQ(request->intrinsics().model(), "SIMPLE_RADIAL");
  ASSERT_EQ(request->intrinsics().params_size(), 4);
  EXPECT_EQ(request->intrinsics().params(0), 500.0);
  EXPECT_EQ(request->intrinsics().params(3), -0.01);
  ASSERT_EQ(request->keypoints_f32().size(), 3u * 2 * sizeof(float));
  std::vector<float> keypoints(6);
  std::memcpy(keypoints.data(), request->keypoints_f32().data(), request->keypoints_f32().size());
  EXPECT_EQ(keypoints, query.keypoints_xy);
  EXPECT_EQ(request->keypoints_xy_size(), 0);  // exactly one keypoint form
  ASSERT_EQ(request->descriptors().size(), 3u * 128);
  EXPECT_EQ(std::memcmp(request->descriptors().data(), query.descriptors.data(), 384), 0);
  EXPECT_EQ(request->overrides().focal_mode().value(), "known");
  EXPECT_EQ(request->overrides().min_inliers().value(), 15u);
  EXPECT_EQ(request->overrides().ransac_seed().value(), 42u);
  EXPECT_FALSE(request->overrides().has_final_ransac_iterations());
  EXPECT_EQ(request->overrides().focal_prior_px().value(), 510.0);
  EXPECT_EQ(request->overrides().focal_prior_relative_sigma().value(), 0.05);
  EXPECT_EQ(request->overrides().min_focal_px().value(), 300.0);
  EXPECT_EQ(request->overrides().max_focal_px().value(), 900.0);
}

TEST(RequestConversion, NoIntrinsicsAndNoOverridesWhenNotGiven) {
  const Query query = SmallQuery(1);
  RequestSettings settings;
  settings.model = "m";
  auto request = MakeLocalizeRequest(query.view(), settings, "");
  ASSERT_TRUE(request.ok()) << request.status().ToString();
  EXPECT_FALSE(request->has_intrinsics());
  EXPECT_FALSE(request->has_overrides());
}

TEST(RequestConversion, RejectsWhatTheServerWouldRejectWithAClearMessage) {
  RequestSettings settings;
  settings.model = "m";
  Query empty = SmallQuery(0);
  auto request = MakeLocalizeRequest(empty.view(), settings, "");
  ASSERT_FALSE(request.ok());
  EXPECT_NE(request.status().message().find("no features"), std::string::npos);

  Query mismatched = SmallQuery(2);
  mismatched.descriptors.resize(200);
  request = MakeLocalizeRequest(mismatched.view(), settings, "");
  ASSERT_FALSE(request.ok());
  EXPECT_EQ(request.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(request.status().message().find("200 descriptor bytes"), std::string::npos) << request.status().ToString();

  Query fisheye = SmallQuery(1);
  fisheye.intrinsics = QueryIntrinsics{5, {1, 2, 3, 4, 5, 6, 7, 8}};
  request = MakeLocalizeRequest(fisheye.view(), settings, "");
  ASSERT_FALSE(request.ok());
  EXPECT_NE(request.status().message().find("camera model id 5"), std::string::npos);

  settings.model.clear();
  const Query fine = SmallQuery(1);
  request = MakeLocalizeRequest(fine.view(), settings, "");
  ASSERT_FALSE(request.ok());
  EXPECT_NE(request.status().message().find("--model"), std::string::npos);
}

TEST(RequestConversion, ResponseBecomesRemoteResultWithNumericDiagnostics) {
  v1::LocalizeResponse response;
  response.set_request_id("q7");
  response.set_success(true);
  response.mutable_cam_from_world_rotation()->set_w(0.5);
  response.mutable_cam_from_world_rotation()->set_x(-0.5);
  response.mutable_cam_from_world_rotation()->set_y(0.5);
  response.mutable_cam_from_world_rotation()->set_z(0.5);
  response.mutable_cam_from_world_translation()->set_x(1);
  response.mutable_cam_from_world_translation()->set_y(2);
  response.mutable_cam_from_world_translation()->set_z(3);
  response.mutable_camera_center()->set_z(-4);
  response.set_focal_length(1434.5);
  response.set_focal_stddev_px(28.5);
  response.set_depth_stddev_m(0.75);
  response.mutable_diagnostics()->set_focal_depth_correlation(-0.99);
  response.set_num_inliers(321);
  response.add_inlier_keypoint_indices(5);
  response.add_inlier_point_ids(99);
  response.mutable_diagnostics()->set_num_matches(12345678901ull);
  response.mutable_diagnostics()->set_focal_known(true);
  response.mutable_diagnostics()->set_pipeline_total_ms(17.25);
  response.set_model("castle");
  response.set_model_version("1");
  response.mutable_timings()->set_queue_wait_ms(0.5);
  response.mutable_timings()->set_total_ms(20.0);
  const RemoteResult r = FromLocalizeResponse(response);
  EXPECT_EQ(r.request_id, "q7");
  EXPECT_TRUE(r.success);
  EXPECT_EQ(r.cam_from_world_rotation.w(), 0.5);
  EXPECT_EQ(r.cam_from_world_rotation.x(), -0.5);
  EXPECT_EQ(r.cam_from_world_translation.z(), 3.0);
  EXPECT_EQ(r.camera_center.z(), -4.0);
  EXPECT_EQ(r.num_inliers, 321u);
  EXPECT_EQ(r.focal_stddev_px, 28.5);
  EXPECT_EQ(r.depth_stddev_m, 0.75);
  EXPECT_EQ(r.diagnostics["focal_depth_correlation"].get<double>(), -0.99);
  EXPECT_EQ(r.inlier_keypoint_indices, std::vector<uint32_t>{5});
  EXPECT_EQ(r.inlier_point_ids, std::vector<uint32_t>{99});
  ASSERT_TRUE(r.diagnostics["num_matches"].is_number_unsigned());
  EXPECT_EQ(r.diagnostics["num_matches"].get<uint64_t>(), 12345678901ull);
  EXPECT_EQ(r.diagnostics["focal_known"], true);
  EXPECT_EQ(r.diagnostics["pipeline_total_ms"].get<double>(), 17.25);
  EXPECT_EQ(r.diagnostics["num_vfc"].get<uint64_t>(), 0u);  // every field present
  EXPECT_EQ(r.server_queue_wait_ms, 0.5);
  EXPECT_EQ(r.server_total_ms, 20.0);
  EXPECT_EQ(r.model, "castle");

  const nlohmann::json j = RemoteResultToJson(r);
  EXPECT_EQ(j["cam_from_world"]["qw"], 0.5);
  EXPECT_EQ(j["num_inliers"], 321);
  EXPECT_EQ(j["focal_stddev_px"], 28.5);
  EXPECT_EQ(j["depth_stddev_m"], 0.75);
  EXPECT_EQ(j["diagnostics"]["num_matches"], 12345678901ull);
}

TEST(RequestConversion, ModelStatusBecomesModelInfo) {
  v1::ModelStatus status;
  status.set_name("castle");
  status.set_version("3");
  status.set_state(v1::MODEL_STATE_READY);
  status.set_num_points(14454);
  status.set_file_bytes(1569660);
  const ModelInfo info = FromModelStatus(status);
  EXPECT_EQ(info.name, "castle");
  EXPECT_EQ(info.version, "3");
  EXPECT_EQ(info.state, "READY");
  EXPECT_EQ(info.num_points, 14454u);
  EXPECT_EQ(ModelInfoToJson(info)["file_bytes"], 1569660);
}

}  // namespace
}  // namespace cpfloc::client
