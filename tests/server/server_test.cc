// The real server on 127.0.0.1 (ephemeral ports), in this process, hosting two castle models.
#include "server/localization_server.h"

#include <gtest/gtest.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <atomic>
#include <condition_variable>
#include <map>
#include <mutex>
#include <thread>

#include "pipeline/localizer.h"
#include "server/castle_models.h"
#include "server/grpc_test_client.h"
#include "test_support/datasets.h"
#include "util/allocator.h"
#include "util/timer.h"

namespace cpfloc::server {
namespace {

using testing::GetCastleModels;

ServerConfig BaseConfig(const testing::CastleModels& castle) {
  static int servers = 0;
  ServerConfig config;
  config.listen_address = "127.0.0.1:0";
  config.metrics_listen_address = "127.0.0.1:0";
  // ModelAdmin on its own 0600 socket; its paths may point into the castle models' folder.
  config.admin.listen = "unix:" + castle.directory + "/admin-" + std::to_string(servers++) + ".sock";
  config.admin.allowed_roots = {castle.directory};
  config.workers = 2;
  config.queue_limit = 32;
  config.max_features_per_request = 10000;
  config.models = {{"castle", "1", castle.castle_path}, {"castle_alt", "1", castle.castle_alt_path}};
  return config;
}

// Fires `requests` at once with the callback client API and collects the statuses.
std::vector<grpc::Status> Burst(v1::Localization::Stub* stub, const std::vector<v1::LocalizeRequest>& requests,
                                std::chrono::milliseconds deadline) {
  std::vector<grpc::Status> statuses(requests.size());
  std::vector<grpc::ClientContext> contexts(requests.size());
  std::vector<v1::LocalizeResponse> responses(requests.size());
  std::mutex mutex;
  std::condition_variable done;
  size_t remaining = requests.size();
  for (size_t i = 0; i < requests.size(); ++i) {
    contexts[i].set_deadline(std::chrono::system_clock::now() + deadline);
    stub->async()->Localize(&contexts[i], &requests[i], &responses[i], [&, i](grpc::Status s) {
      std::lock_guard lock(mutex);
      statuses[i] = s;
      if (--remaining == 0) done.notify_all();
    });
  }
  std::unique_lock lock(mutex);
  done.wait_for(lock, std::chrono::seconds(30), [&] { return remaining == 0; });
  return statuses;
}

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
    castle_ = &GetCastleModels(dataset);
    ASSERT_TRUE(castle_->error.empty()) << castle_->error;
    auto server = LocalizationServer::Start(BaseConfig(*castle_));
    ASSERT_TRUE(server.ok()) << server.status().ToString();
    server_ = std::move(server).value();
    channel_ = testing::Connect(server_->address());
    stub_ = v1::Localization::NewStub(channel_);
    admin_ = v1::ModelAdmin::NewStub(testing::Connect(server_->admin_address()));
  }
  void TearDown() override {
    if (server_) server_->Shutdown(std::chrono::seconds(5));
  }

  grpc::Status Localize(const v1::LocalizeRequest& request, v1::LocalizeResponse* response) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    return stub_->Localize(&context, request, response);
  }

  const testing::CastleModels* castle_ = nullptr;
  std::unique_ptr<LocalizationServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Localization::Stub> stub_;
  std::unique_ptr<v1::ModelAdmin::Stub> admin_;
};

TEST_F(ServerTest, LocalizeGivesTheInProcessPose) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  for (const char* model_name : {"castle", "castle_alt"}) {
    const std::string path = std::string(model_name) == "castle" ? castle_->castle_path : castle_->castle_alt_path;
    auto model = Model::Open(path);
    ASSERT_TRUE(model.ok());
    auto options = LocalizerOptions::Preset("dubrovnik");
    ASSERT_TRUE(options.ok());
    options->cascade.signature_bits = (*model)->signature_bits();
    options->max_features = 10000;
    options->max_image_dimension = 20000;
    auto localizer = Localizer::Create(*model, *options);
    ASSERT_TRUE(localizer.ok()) << localizer.status().ToString();
    std::vector<double> server_ms, client_ms, in_process_ms;
    size_t localized = 0;
    for (size_t i = 0; i < castle_->loaded_queries.size(); ++i) {
      const Query& query = castle_->loaded_queries[i];
      Timer in_process;
      auto expected = (*localizer)->Localize(query.view());
      in_process_ms.push_back(in_process.ElapsedMs());
      ASSERT_TRUE(expected.ok()) << expected.status().ToString();
      auto request = testing::MakeLocalizeRequest(query, model_name, castle_->queries[i].name);
      request.set_return_inliers(true);
      v1::LocalizeResponse response;
      Timer round_trip;
      const grpc::Status status = Localize(request, &response);
      client_ms.push_back(round_trip.ElapsedMs());
      ASSERT_TRUE(status.ok()) << status.error_message();
      server_ms.push_back(response.timings().total_ms());
      EXPECT_EQ(response.request_id(), castle_->queries[i].name);
      EXPECT_EQ(response.model(), model_name);
      EXPECT_EQ(response.model_version(), "1");
      ASSERT_EQ(response.success(), expected->success) << response.failure_reason();
      localized += response.success() ? 1 : 0;
      EXPECT_EQ(response.num_inliers(), expected->num_inliers);
      EXPECT_NEAR(response.cam_from_world_rotation().w(), expected->cam_from_world_rotation.w(), 1e-12);
      EXPECT_NEAR(response.cam_from_world_rotation().x(), expected->cam_from_world_rotation.x(), 1e-12);
      EXPECT_NEAR(response.cam_from_world_rotation().y(), expected->cam_from_world_rotation.y(), 1e-12);
      EXPECT_NEAR(response.cam_from_world_rotation().z(), expected->cam_from_world_rotation.z(), 1e-12);
      EXPECT_NEAR(response.cam_from_world_translation().x(), expected->cam_from_world_translation.x(), 1e-9);
      EXPECT_NEAR(response.cam_from_world_translation().y(), expected->cam_from_world_translation.y(), 1e-9);
      EXPECT_NEAR(response.cam_from_world_translation().z(), expected->cam_from_world_translation.z(), 1e-9);
      EXPECT_NEAR(response.camera_center().x(), expected->camera_center.x(), 1e-9);
      EXPECT_NEAR(response.focal_length(), expected->focal_length, 1e-9);
      EXPECT_EQ(response.inlier_keypoint_indices_size(), static_cast<int>(expected->inlier_query_indices.size()));
      EXPECT_EQ(response.diagnostics().num_matches(), expected->cascade.num_matches);
      EXPECT_EQ(response.diagnostics().num_selected(), expected->cascade.num_selected);
      EXPECT_GT(response.timings().compute_ms(), 0.0);
      EXPECT_GE(response.timings().total_ms(), response.timings().compute_ms());
    }
    EXPECT_GE(localized, castle_->loaded_queries.size() - 1) << model_name;
    auto median = [](std::vector<double> v) { std::sort(v.begin(), v.end()); return v[v.size() / 2]; };
    std::printf("[ figures  ] %s: median in-process %.2f ms, server total %.2f ms, client round trip %.2f ms\n",
                model_name, median(in_process_ms), median(server_ms), median(client_ms));
  }
}

TEST_F(ServerTest, EveryValidationErrorNamesTheFieldAndLimit) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const v1::LocalizeRequest good = testing::MakeLocalizeRequest(castle_->loaded_queries[0], "castle", "v");
  struct Case {
    const char* what;
    std::function<void(v1::LocalizeRequest*)> mutate;
    const char* expected_text;
  };
  const std::vector<Case> cases = {
      {"no model", [](auto* r) { r->clear_model(); }, "model is empty"},
      {"zero width", [](auto* r) { r->set_image_width(0); }, "image_width x image_height is 0x"},
      {"huge height", [](auto* r) { r->set_image_height(50000); }, "must be in [1, 20000]"},
      {"odd keypoint values", [](auto* r) { r->mutable_keypoints_xy()->RemoveLast(); }, "2 (x, y) per keypoint"},
      {"both keypoint forms", [](auto* r) { r->set_keypoints_f32(std::string(8, '\0')); }, "both set"},
      {"bytes form not 8 per keypoint",
       [](auto* r) { r->clear_keypoints_xy(); r->set_keypoints_f32(std::string(12, '\0')); }, "8 (two float32)"},
      {"no features", [](auto* r) { r->clear_keypoints_xy(); r->clear_descriptors(); }, "need at least 1 keypoint"},
      {"descriptor count mismatch",
       [](auto* r) { r->mutable_descriptors()->resize(r->descriptors().size() - 128); }, "must be 128 per keypoint"},
      {"descriptor bytes not 128 each",
       [](auto* r) { r->mutable_descriptors()->push_back('\1'); }, "must be 128 per keypoint"},
      {"NaN coordinate", [](auto* r) { r->set_keypoints_xy(3, std::nanf("")); }, "keypoint 1 has a NaN or infinite"},
      {"infinite coordinate", [](auto* r) { r->set_keypoints_xy(0, INFINITY); }, "keypoint 0 has a NaN or infinite"},
      {"outside the image", [](auto* r) { r->set_keypoints_xy(4, 5000.0f); }, "keypoint 2 (5000"},
      {"negative coordinate", [](auto* r) { r->set_keypoints_xy(1, -1.0f); }, "outside the image"},
      {"too many features",
       [](auto* r) {
         while (r->keypoints_xy_size() / 2 <= 10000) {
           r->add_keypoints_xy(1.0f);
           r->add_keypoints_xy(1.0f);
           r->mutable_descriptors()->append(128, '\0');
         }
       },
       "the limit (max_features_per_request) is 10000"},
      {"unknown camera model", [](auto* r) { r->mutable_intrinsics()->set_model("FISHEYE"); },
       "intrinsics.model is 'FISHEYE'; must be one of SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV"},
      {"wrong parameter count", [](auto* r) { r->mutable_intrinsics()->mutable_params()->RemoveLast(); }, "intrinsics: camera SIMPLE_RADIAL: got 3 params, expected 4"},
      {"negative focal", [](auto* r) { r->mutable_intrinsics()->set_params(0, -5.0); }, "intrinsics"},
      {"NaN intrinsic", [](auto* r) { r->mutable_intrinsics()->set_params(3, std::nan("")); }, "not finite"},
      // Issue 13: absurd distortion gave "success" with the camera 90 km away.
      {"huge distortion", [](auto* r) { r->mutable_intrinsics()->set_params(3, 1e10); }, "distortion k = 1e+10 is outside [-10, 10]"},
      {"negative distortion", [](auto* r) { r->mutable_intrinsics()->set_params(3, -1e6); }, "distortion k = -1e+06 is outside"},
      {"enormous distortion", [](auto* r) { r->mutable_intrinsics()->set_params(3, 1e300); }, "distortion k = 1e+300 is outside"},
      {"focal mode", [](auto* r) { r->mutable_overrides()->mutable_focal_mode()->set_value("guess"); }, "overrides.focal_mode is 'guess'"},
      {"known focal without intrinsics",
       [](auto* r) { r->clear_intrinsics(); r->mutable_overrides()->mutable_focal_mode()->set_value("known"); }, "intrinsics is not set"},
      {"iterations", [](auto* r) { r->mutable_overrides()->mutable_final_ransac_iterations()->set_value(1000000); }, "overrides.final_ransac_iterations is 1000000; must be in [1, 10000]"},
      {"aux iterations", [](auto* r) { r->mutable_overrides()->mutable_auxiliary_ransac_iterations()->set_value(0); }, "overrides.auxiliary_ransac_iterations is 0"},
      {"threshold", [](auto* r) { r->mutable_overrides()->mutable_final_inlier_threshold_px()->set_value(-1); }, "overrides.final_inlier_threshold_px"},
      {"geometry threshold", [](auto* r) { r->mutable_overrides()->mutable_geometry_filter_threshold_px()->set_value(1000); }, "overrides.geometry_filter_threshold_px"},
      {"min inliers", [](auto* r) { r->mutable_overrides()->mutable_min_inliers()->set_value(2); }, "overrides.min_inliers is 2; must be in [3, 1000]"},
      {"coarse probes", [](auto* r) { r->mutable_overrides()->mutable_coarse_probes()->set_value(64); }, "overrides.coarse_probes is 64"},
      {"focal prior without sigma", [](auto* r) { r->mutable_overrides()->mutable_focal_prior_px()->set_value(1400); }, "overrides.focal_prior_relative_sigma is missing"},
      {"focal prior sigma", [](auto* r) {
         r->mutable_overrides()->mutable_focal_prior_px()->set_value(1400);
         r->mutable_overrides()->mutable_focal_prior_relative_sigma()->set_value(20);
       }, "overrides.focal_prior_relative_sigma is 20"},
      {"min focal", [](auto* r) { r->mutable_overrides()->mutable_min_focal_px()->set_value(-5); }, "overrides.min_focal_px is -5"},
      {"empty focal range", [](auto* r) {
         r->mutable_overrides()->mutable_min_focal_px()->set_value(2000);
         r->mutable_overrides()->mutable_max_focal_px()->set_value(1000);
       }, "max_focal_px is 1000"},
      {"unknown preset", [](auto* r) { r->mutable_overrides()->mutable_preset()->set_value("papers"); }, "overrides.preset: preset 'papers' is unknown; known presets: dubrovnik, robotcar, aachen, sf0, paper"},
      // Issue 15: pose priors.
      {"prior NaN position", [](auto* r) { r->mutable_prior()->set_radius_m(5); r->mutable_prior()->mutable_position()->set_y(std::nan("")); }, "prior.position is (0, NaN, 0); must be finite"},
      {"prior negative radius", [](auto* r) { r->mutable_prior()->set_radius_m(-3); }, "prior.radius_m is -3; must be in (0, 10000000] metres"},
      {"prior without radius", [](auto* r) { r->mutable_prior(); }, "prior.radius_m is 0"},
      {"prior NaN radius", [](auto* r) { r->mutable_prior()->set_radius_m(std::nan("")); }, "prior.radius_m is NaN"},
      {"prior non-unit quaternion", [](auto* r) {
         r->mutable_prior()->set_radius_m(5);
         r->mutable_prior()->mutable_cam_from_world_rotation()->set_w(2);
         r->mutable_prior()->set_max_angle_deg(10);
       }, "prior.cam_from_world_rotation has norm 2; must be a unit quaternion"},
      {"prior tolerance out of range", [](auto* r) {
         r->mutable_prior()->set_radius_m(5);
         r->mutable_prior()->mutable_cam_from_world_rotation()->set_w(1);
         r->mutable_prior()->set_max_angle_deg(200);
       }, "prior.max_angle_deg is 200; must be in (0, 180] degrees"},
      {"prior tolerance without orientation", [](auto* r) {
         r->mutable_prior()->set_radius_m(5);
         r->mutable_prior()->set_max_angle_deg(10);
       }, "prior.max_angle_deg is 10.000000 without cam_from_world_rotation or gravity"},
      {"prior gravity half given", [](auto* r) {
         r->mutable_prior()->set_radius_m(5);
         r->mutable_prior()->mutable_gravity_camera()->set_y(1);
         r->mutable_prior()->set_max_angle_deg(10);
       }, "prior.gravity_world is missing"},
      {"negative timestamp", [](auto* r) { r->set_timestamp_s(-1); }, "timestamp_s is -1"},
  };
  for (const Case& c : cases) {
    v1::LocalizeRequest request = good;
    c.mutate(&request);
    v1::LocalizeResponse response;
    const grpc::Status status = Localize(request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.what;
    EXPECT_NE(status.error_message().find(c.expected_text), std::string::npos)
        << c.what << ": " << status.error_message();
  }
  // The server still answers after all of that, and the bytes form of keypoints works.
  v1::LocalizeRequest bytes_form = good;
  bytes_form.clear_keypoints_xy();
  const auto& xy = castle_->loaded_queries[0].keypoints_xy;
  bytes_form.set_keypoints_f32(std::string(reinterpret_cast<const char*>(xy.data()), xy.size() * sizeof(float)));
  v1::LocalizeResponse a, b;
  ASSERT_TRUE(Localize(good, &a).ok());
  ASSERT_TRUE(Localize(bytes_form, &b).ok());
  EXPECT_EQ(a.num_inliers(), b.num_inliers());
  EXPECT_EQ(a.cam_from_world_translation().x(), b.cam_from_world_translation().x());
  // In-bounds overrides are applied: a far tighter final threshold keeps fewer inliers.
  ASSERT_TRUE(a.success());
  v1::LocalizeRequest overridden = good;
  overridden.mutable_overrides()->mutable_final_inlier_threshold_px()->set_value(0.05);
  overridden.mutable_overrides()->mutable_refine_final_pose()->set_value(false);
  v1::LocalizeResponse strict;
  ASSERT_TRUE(Localize(overridden, &strict).ok());
  EXPECT_LT(strict.num_inliers(), a.num_inliers());
  // Unknown focal: the response carries the focal and depth sigmas; a tight, right focal prior
  // narrows them, and a focal range that excludes the true focal moves the PFL focal into it.
  v1::LocalizeRequest unknown = good;
  unknown.mutable_overrides()->mutable_focal_mode()->set_value("unknown");
  v1::LocalizeResponse free, with_prior, with_range;
  ASSERT_TRUE(Localize(unknown, &free).ok());
  ASSERT_TRUE(free.success()) << free.failure_reason();
  EXPECT_GT(free.focal_stddev_px(), 0.0);
  EXPECT_GT(free.depth_stddev_m(), 0.0);
  EXPECT_GT(free.diagnostics().refinement_pixel_sigma(), 0.0);
  v1::LocalizeRequest prior = unknown;
  prior.mutable_overrides()->mutable_focal_prior_px()->set_value(free.focal_length());
  prior.mutable_overrides()->mutable_focal_prior_relative_sigma()->set_value(1e-5);
  ASSERT_TRUE(Localize(prior, &with_prior).ok());
  ASSERT_TRUE(with_prior.success());
  EXPECT_LT(with_prior.focal_stddev_px(), 0.5 * free.focal_stddev_px());
  v1::LocalizeRequest range = unknown;
  range.mutable_overrides()->mutable_min_focal_px()->set_value(1.2 * free.focal_length());
  range.mutable_overrides()->mutable_max_focal_px()->set_value(1.5 * free.focal_length());
  ASSERT_TRUE(Localize(range, &with_range).ok());
  if (with_range.diagnostics().auxiliary_inliers() > 0) {
    EXPECT_GE(with_range.diagnostics().principal_focal_length(), 1.2 * free.focal_length());
    EXPECT_LE(with_range.diagnostics().principal_focal_length(), 1.5 * free.focal_length());
  } else {  // no P4Pf pose in that range at all
    EXPECT_FALSE(with_range.success());
    EXPECT_NE(with_range.failure_reason().find("auxiliary"), std::string::npos);
  }
}

// overrides.preset = "paper" runs the paper preset (here with a known focal, the server's mode
// for a request with intrinsics): the in-process pose of LocalizerOptions::PaperPreset(),
// which differs from the server's default pose (no refinement, fixed iterations, ...).
TEST_F(ServerTest, PaperPresetOverrideGivesTheInProcessPaperPose) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto model = Model::Open(castle_->castle_path);
  ASSERT_TRUE(model.ok());
  LocalizerOptions paper = LocalizerOptions::PaperPreset();
  paper.max_features = 10000;
  paper.max_image_dimension = 20000;
  auto localizer = Localizer::Create(*model, paper);
  ASSERT_TRUE(localizer.ok()) << localizer.status().ToString();
  const Query& query = castle_->loaded_queries[0];
  auto expected = (*localizer)->Localize(query.view());
  ASSERT_TRUE(expected.ok()) << expected.status().ToString();
  ASSERT_TRUE(expected->success);
  auto request = testing::MakeLocalizeRequest(query, "castle", "paper");
  v1::LocalizeResponse by_default;
  ASSERT_TRUE(Localize(request, &by_default).ok());
  request.mutable_overrides()->mutable_preset()->set_value("paper");
  v1::LocalizeResponse response;
  const grpc::Status status = Localize(request, &response);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_TRUE(response.success()) << response.failure_reason();
  EXPECT_EQ(response.num_inliers(), expected->num_inliers);
  EXPECT_EQ(response.diagnostics().num_matches(), expected->cascade.num_matches);
  EXPECT_NEAR(response.cam_from_world_translation().x(), expected->cam_from_world_translation.x(), 1e-9);
  EXPECT_NEAR(response.cam_from_world_translation().z(), expected->cam_from_world_translation.z(), 1e-9);
  EXPECT_EQ(response.diagnostics().refinement_ms(), 0.0);  // the paper has no refinement
  EXPECT_GT(by_default.diagnostics().refinement_ms(), 0.0);
  EXPECT_NE(response.diagnostics().num_matches(), by_default.diagnostics().num_matches());  // 4 probes
}

TEST_F(ServerTest, UnknownModelOrVersionIsNotFound) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto request = testing::MakeLocalizeRequest(castle_->loaded_queries[0], "atlantis", "x");
  v1::LocalizeResponse response;
  grpc::Status status = Localize(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(status.error_message().find("atlantis"), std::string::npos);
  request.set_model("castle");
  request.set_model_version("9");
  status = Localize(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(status.error_message().find("no version '9'"), std::string::npos);
  grpc::ClientContext context;
  v1::GetModelStatusRequest status_request;
  status_request.set_model("atlantis");
  v1::ModelStatus model_status;
  EXPECT_EQ(stub_->GetModelStatus(&context, status_request, &model_status).error_code(),
            grpc::StatusCode::NOT_FOUND);
}

TEST_F(ServerTest, ListModelsAndStatus) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  grpc::ClientContext context;
  v1::ListModelsResponse list;
  ASSERT_TRUE(stub_->ListModels(&context, v1::ListModelsRequest(), &list).ok());
  ASSERT_EQ(list.models_size(), 2);
  EXPECT_EQ(list.models(0).name(), "castle");
  EXPECT_EQ(list.models(0).state(), v1::MODEL_STATE_READY);
  EXPECT_EQ(list.models(0).num_points(), 14454u);
  EXPECT_GT(list.models(0).file_bytes(), 0u);
  EXPECT_EQ(list.models(1).name(), "castle_alt");
  EXPECT_EQ(list.models(1).num_words(), 400u);
}

TEST_F(ServerTest, StreamAnswersEveryFrameInOrder) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  grpc::ClientContext context;
  auto stream = stub_->LocalizeStream(&context);
  std::vector<std::string> ids;
  for (int round = 0; round < 2; ++round) {
    for (size_t i = 0; i < castle_->loaded_queries.size(); ++i) {
      const std::string id = std::to_string(round) + "/" + castle_->queries[i].name;
      ids.push_back(id);
      ASSERT_TRUE(stream->Write(testing::MakeLocalizeRequest(castle_->loaded_queries[i],
                                                             round == 0 ? "castle" : "castle_alt", id)));
    }
  }
  stream->WritesDone();
  std::vector<std::string> answered;
  v1::LocalizeResponse response;
  while (stream->Read(&response)) {
    answered.push_back(response.request_id());
    EXPECT_EQ(response.model(), answered.size() <= castle_->loaded_queries.size() ? "castle" : "castle_alt");
  }
  EXPECT_TRUE(stream->Finish().ok());
  EXPECT_EQ(answered, ids);

  // A bad frame ends the stream with its status.
  grpc::ClientContext bad_context;
  auto bad = stub_->LocalizeStream(&bad_context);
  auto request = testing::MakeLocalizeRequest(castle_->loaded_queries[0], "castle", "bad");
  request.set_image_width(0);
  bad->Write(request);
  bad->WritesDone();
  while (bad->Read(&response)) {
  }
  EXPECT_EQ(bad->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

// Issue 15: a prior is reported in the diagnostics; a prior off the map matches no image and
// the answer is the global search's; on a stream the last localized pose is the next frame's
// prior unless the frame resets it or brings its own.
TEST_F(ServerTest, PriorsAreReportedAndTheStreamCarriesTheLastPose) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  v1::LocalizeRequest request = testing::MakeLocalizeRequest(castle_->loaded_queries[0], "castle", "global");
  v1::LocalizeResponse global;
  ASSERT_TRUE(Localize(request, &global).ok());
  ASSERT_TRUE(global.success());
  EXPECT_FALSE(global.diagnostics().prior_given());

  v1::LocalizeRequest with_prior = request;
  *with_prior.mutable_prior()->mutable_position() = global.camera_center();
  with_prior.mutable_prior()->set_radius_m(20);
  v1::LocalizeResponse near;
  ASSERT_TRUE(Localize(with_prior, &near).ok());
  EXPECT_TRUE(near.success());
  EXPECT_TRUE(near.diagnostics().prior_given());
  EXPECT_TRUE(near.diagnostics().prior_used());
  EXPECT_GT(near.diagnostics().prior_images_kept(), 0u);
  EXPECT_FALSE(near.diagnostics().prior_from_stream());
  EXPECT_EQ(near.diagnostics().prior_radius_m(), 20);
  EXPECT_EQ(global.diagnostics().prior_hamming_threshold(), 19u);  // tau
  EXPECT_GE(near.diagnostics().prior_hamming_threshold(), 19u);    // tau, or wider in the region

  with_prior.mutable_prior()->mutable_position()->set_x(global.camera_center().x() + 1e6);
  v1::LocalizeResponse off;
  ASSERT_TRUE(Localize(with_prior, &off).ok());
  EXPECT_TRUE(off.success()) << off.failure_reason();
  EXPECT_TRUE(off.diagnostics().prior_matched_no_image());
  EXPECT_TRUE(off.diagnostics().prior_fell_back());
  EXPECT_NE(off.diagnostics().prior_failure_reason().find("no map image"), std::string::npos);
  EXPECT_EQ(off.diagnostics().prior_restricted_ms(), 0.0);  // no restricted attempt ran
  EXPECT_FALSE(near.diagnostics().prior_slack_retry());      // localized at tau

  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  auto stream = stub_->LocalizeStream(&context);
  v1::LocalizeResponse response;
  std::vector<v1::LocalizeResponse> answers;
  const auto send = [&](v1::LocalizeRequest frame) {
    ASSERT_TRUE(stream->Write(frame));
    ASSERT_TRUE(stream->Read(&response));
    answers.push_back(response);
  };
  request.set_timestamp_s(100.0);
  send(request);                          // no state yet: global
  request.set_timestamp_s(100.5);
  send(request);                          // the first frame's pose, radius 20 + 10 x 0.5 s
  request.set_reset_stream_prior(true);
  send(request);                          // reset: global again
  request.set_reset_stream_prior(false);
  send(with_prior);                       // its own prior (off the map) wins over the stream's
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
  ASSERT_EQ(answers.size(), 4u);
  for (const auto& a : answers) EXPECT_TRUE(a.success()) << a.failure_reason();
  EXPECT_FALSE(answers[0].diagnostics().prior_given());
  EXPECT_TRUE(answers[1].diagnostics().prior_given());
  EXPECT_TRUE(answers[1].diagnostics().prior_from_stream());
  EXPECT_TRUE(answers[1].diagnostics().prior_used());
  EXPECT_DOUBLE_EQ(answers[1].diagnostics().prior_radius_m(), 25.0);
  EXPECT_FALSE(answers[2].diagnostics().prior_given());
  EXPECT_TRUE(answers[3].diagnostics().prior_given());
  EXPECT_FALSE(answers[3].diagnostics().prior_from_stream());
  EXPECT_TRUE(answers[3].diagnostics().prior_matched_no_image());
}

TEST_F(ServerTest, HealthPerModelAndReflection) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  int serving = -1;
  ASSERT_TRUE(testing::HealthCheck(channel_.get(), "", &serving).ok());
  EXPECT_EQ(serving, 1);
  ASSERT_TRUE(testing::HealthCheck(channel_.get(), "castle", &serving).ok());
  EXPECT_EQ(serving, 1);
  EXPECT_EQ(testing::HealthCheck(channel_.get(), "atlantis", &serving).error_code(), grpc::StatusCode::NOT_FOUND);
  auto unloaded = server_->models().Unload("castle_alt", std::chrono::seconds(5));
  ASSERT_TRUE(unloaded.ok());
  ASSERT_TRUE(testing::HealthCheck(channel_.get(), "castle_alt", &serving).ok());
  EXPECT_EQ(serving, 2);  // NOT_SERVING

  std::vector<std::string> services;
  const grpc::Status reflected = testing::ListServicesByReflection(channel_.get(), &services);
  ASSERT_TRUE(reflected.ok()) << reflected.error_message();
  for (const char* expected : {"cpfloc.v1.Localization", "grpc.health.v1.Health"}) {
    EXPECT_NE(std::find(services.begin(), services.end(), expected), services.end()) << expected;
  }
  // The admin plane is not on the public listener at all.
  EXPECT_EQ(std::find(services.begin(), services.end(), "cpfloc.v1.ModelAdmin"), services.end());
  auto admin_channel = testing::Connect(server_->admin_address());
  std::vector<std::string> admin_services;
  ASSERT_TRUE(testing::ListServicesByReflection(admin_channel.get(), &admin_services).ok());
  EXPECT_NE(std::find(admin_services.begin(), admin_services.end(), "cpfloc.v1.ModelAdmin"), admin_services.end());
  ASSERT_TRUE(testing::HealthCheck(admin_channel.get(), "castle", &serving).ok());
  EXPECT_EQ(serving, 1);
}

TEST_F(ServerTest, ModelAdminIsUnimplementedOnThePublicListener) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto public_admin = v1::ModelAdmin::NewStub(channel_);
  grpc::ClientContext context;
  v1::UnloadModelRequest unload;
  unload.set_name("castle");
  v1::UnloadModelResponse response;
  EXPECT_EQ(public_admin->UnloadModel(&context, unload, &response).error_code(), grpc::StatusCode::UNIMPLEMENTED);
  EXPECT_TRUE(server_->models().Acquire("castle").ok());
  // Paths: the public list shows none, the admin list shows them.
  grpc::ClientContext list_context, admin_context;
  v1::ListModelsResponse listed, admin_listed;
  ASSERT_TRUE(stub_->ListModels(&list_context, v1::ListModelsRequest(), &listed).ok());
  ASSERT_TRUE(admin_->ListModels(&admin_context, v1::ListModelsRequest(), &admin_listed).ok());
  ASSERT_EQ(listed.models_size(), 2);
  ASSERT_EQ(admin_listed.models_size(), 2);
  EXPECT_EQ(listed.models(0).path(), "");
  EXPECT_EQ(admin_listed.models(0).path(), castle_->castle_path);
}

TEST_F(ServerTest, MetricsCountTheRequests) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  ASSERT_FALSE(server_->metrics_address().empty());
  auto request = testing::MakeLocalizeRequest(castle_->loaded_queries[0], "castle", "m");
  v1::LocalizeResponse response;
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(Localize(request, &response).ok());
  request.set_image_width(0);
  EXPECT_FALSE(Localize(request, &response).ok());
  request.set_model("atlantis");
  EXPECT_FALSE(Localize(request, &response).ok());
  const std::string http = testing::HttpGet(server_->metrics_address(), "/metrics");
  ASSERT_NE(http.find("200 OK"), std::string::npos) << http;
  EXPECT_EQ(testing::MetricValue(http, "cpfloc_requests_total{model=\"castle\",status=\"OK\"}"), 3);
  EXPECT_EQ(testing::MetricValue(http, "cpfloc_requests_total{model=\"castle\",status=\"INVALID_ARGUMENT\"}"), 1);
  EXPECT_EQ(testing::MetricValue(http, "cpfloc_requests_total{model=\"_unknown\",status=\"NOT_FOUND\"}"), 1);
  EXPECT_EQ(testing::MetricValue(http, "cpfloc_request_latency_seconds_count{model=\"castle\"}"), 4);
  EXPECT_EQ(testing::MetricValue(http, "cpfloc_queue_depth"), 0);
  EXPECT_GT(testing::MetricValue(http, "cpfloc_model_mapped_bytes{model=\"castle\",version=\"1\"}"), 0);
  EXPECT_GT(testing::MetricValue(http, "cpfloc_model_derived_bytes{model=\"castle\",version=\"1\"}"), 0);
  EXPECT_GT(testing::MetricValue(http, "cpfloc_process_resident_bytes"), 0);
  if (CurrentHeapUsage().available) {  // glibc's heap (not under AddressSanitizer)
    EXPECT_GT(testing::MetricValue(http, "cpfloc_heap_bytes{state=\"in_use\"}"), 0);
    EXPECT_GE(testing::MetricValue(http, "cpfloc_heap_bytes{state=\"retained\"}"), 0);
  } else {
    EXPECT_EQ(http.find("cpfloc_heap_bytes"), std::string::npos);
  }
  EXPECT_NE(testing::HttpGet(server_->metrics_address(), "/nope").find("404"), std::string::npos);
}

TEST_F(ServerTest, ReloadAndUnloadUnderLoadFailNoRequest) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  {
    grpc::ClientContext context;
    v1::LoadModelRequest load;
    load.set_name("busy");
    load.set_path(castle_->castle_path);
    v1::ModelStatus status;
    ASSERT_TRUE(admin_->LoadModel(&context, load, &status).ok());
    EXPECT_EQ(status.state(), v1::MODEL_STATE_READY);
  }
  std::weak_ptr<const Model> first_version = server_->models().Acquire("busy").value()->model;
  std::atomic<int> ok{0}, failed{0};
  std::atomic<bool> stop{false};
  std::vector<std::thread> clients;
  for (int t = 0; t < 3; ++t) {
    clients.emplace_back([&, t] {
      for (int i = 0; i < 200 && !stop.load(); ++i) {
        auto request = testing::MakeLocalizeRequest(castle_->loaded_queries[(t + i) % 6], "busy", "r");
        v1::LocalizeResponse response;
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
        if (stub_->Localize(&context, request, &response).ok()) ++ok; else ++failed;
      }
    });
  }
  auto reload = [&](const std::string& path, const std::string& version) {
    grpc::ClientContext context;
    v1::ReloadModelRequest request;
    request.set_name("busy");
    request.set_path(path);
    request.set_version(version);
    v1::ModelStatus status;
    return admin_->ReloadModel(&context, request, &status);
  };
  while (ok.load() < 5) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ASSERT_TRUE(reload(castle_->castle_alt_path, "2").ok());
  const int after_first = ok.load();
  while (ok.load() < after_first + 5) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ASSERT_TRUE(reload(castle_->castle_path, "3").ok());
  const int after_second = ok.load();
  while (ok.load() < after_second + 5) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  stop = true;
  for (auto& c : clients) c.join();
  EXPECT_EQ(failed.load(), 0);
  EXPECT_GE(ok.load(), 15);
  EXPECT_TRUE(first_version.expired());  // released once its requests finished
  EXPECT_EQ(server_->models().Acquire("busy").value()->spec.version, "3");

  // Unload with requests queued and running: every accepted request completes.
  std::weak_ptr<const Model> serving = server_->models().Acquire("busy").value()->model;
  std::vector<v1::LocalizeRequest> burst;
  for (int i = 0; i < 12; ++i) burst.push_back(testing::MakeLocalizeRequest(castle_->loaded_queries[i % 6], "busy", "u"));
  std::vector<grpc::Status> statuses;
  std::thread burst_thread([&] { statuses = Burst(stub_.get(), burst, std::chrono::seconds(20)); });
  // Wait until the server holds several of them (running and queued).
  uint64_t in_flight = 0;
  for (int i = 0; i < 20000 && in_flight < 3; ++i) {
    auto info = server_->models().Get("busy");
    if (info.ok()) in_flight = info->requests_in_flight;
    if (in_flight < 3) std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  grpc::ClientContext context;
  v1::UnloadModelRequest unload;
  unload.set_name("busy");
  v1::UnloadModelResponse unloaded;
  ASSERT_TRUE(admin_->UnloadModel(&context, unload, &unloaded).ok());
  EXPECT_TRUE(unloaded.drained());
  EXPECT_TRUE(serving.expired());
  burst_thread.join();
  size_t succeeded = 0;
  for (const auto& s : statuses) {
    // Only requests that arrived after the unload began may be refused, as unknown.
    EXPECT_TRUE(s.ok() || s.error_code() == grpc::StatusCode::NOT_FOUND) << s.error_message();
    succeeded += s.ok() ? 1 : 0;
  }
  EXPECT_GE(succeeded, in_flight);
  EXPECT_GE(in_flight, 3u);
}

TEST(ServerLimits, FullQueueAndExpiredDeadlines) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const auto& castle = GetCastleModels(dataset);
  ASSERT_TRUE(castle.error.empty()) << castle.error;
  ServerConfig config = BaseConfig(castle);
  config.workers = 1;
  config.queue_limit = 2;
  auto server = LocalizationServer::Start(config);
  ASSERT_TRUE(server.ok()) << server.status().ToString();
  auto stub = v1::Localization::NewStub(testing::Connect((*server)->address()));
  std::vector<v1::LocalizeRequest> burst;
  for (int i = 0; i < 24; ++i) burst.push_back(testing::MakeLocalizeRequest(castle.loaded_queries[i % 6], "castle", "q"));
  size_t ok = 0, exhausted = 0;
  for (const auto& s : Burst(stub.get(), burst, std::chrono::seconds(20))) {
    ok += s.ok() ? 1 : 0;
    exhausted += s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED ? 1 : 0;
    EXPECT_TRUE(s.ok() || s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  }
  EXPECT_GE(ok, 3u);  // at least the worker's and the queue's
  EXPECT_GT(exhausted, 0u);
  EXPECT_EQ((*server)->metrics().RequestCount("castle", "RESOURCE_EXHAUSTED"), exhausted);

  // Deadlines shorter than the queue wait: the queued work is skipped, not computed. The
  // deadline is 1.5 round trips of one call (at least 25 ms): long enough for the calls to reach
  // the server, too short for the later ones to wait for the single worker, however slow this
  // build or machine is (under ThreadSanitizer a call takes seconds).
  (*server)->Shutdown(std::chrono::seconds(5));
  config.queue_limit = 32;
  server = LocalizationServer::Start(config);
  ASSERT_TRUE(server.ok());
  stub = v1::Localization::NewStub(testing::Connect((*server)->address()));
  const auto timed_start = std::chrono::steady_clock::now();
  ASSERT_TRUE(Burst(stub.get(), {burst[0]}, std::chrono::seconds(60))[0].ok());
  const auto round_trip = std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - timed_start);
  const auto deadline = std::max(std::chrono::milliseconds(25), round_trip * 3 / 2);
  size_t expired = 0;
  for (const auto& s : Burst(stub.get(), burst, deadline)) {
    expired += s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED ? 1 : 0;
    EXPECT_TRUE(s.ok() || s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) << s.error_message();
  }
  EXPECT_GT(expired, 0u);
  (*server)->Shutdown(std::chrono::seconds(5));  // waits for the workers: counters are final
  const uint64_t computed = (*server)->metrics().RequestCount("castle", "OK") - 1;  // not the timed call
  const uint64_t skipped = (*server)->metrics().RequestCount("castle", "DEADLINE_EXCEEDED");
  EXPECT_GT(skipped, 0u) << "deadline " << deadline.count() << " ms";
  EXPECT_LT(computed, burst.size());
  // (Calls whose deadline passed before they even reached a handler are not counted at all.)
  EXPECT_LE(computed + skipped, burst.size());
}

// Issue 13 (9): FULL_OPENCV is in the list the API documents, and works: the castle query's
// SIMPLE_RADIAL (f, cx, cy, k) written as FULL_OPENCV (f, f, cx, cy, k, 0, ...) gives its pose.
TEST_F(ServerTest, FullOpenCvIntrinsicsGiveTheSamePose) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const v1::LocalizeRequest radial = testing::MakeLocalizeRequest(castle_->loaded_queries[0], "castle", "radial");
  ASSERT_EQ(radial.intrinsics().model(), "SIMPLE_RADIAL");
  v1::LocalizeRequest full = radial;
  const auto& p = radial.intrinsics().params();
  full.mutable_intrinsics()->set_model("FULL_OPENCV");
  full.mutable_intrinsics()->clear_params();
  for (double v : {p[0], p[0], p[1], p[2], p[3], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0}) {
    full.mutable_intrinsics()->add_params(v);
  }
  v1::LocalizeResponse a, b;
  ASSERT_TRUE(Localize(radial, &a).ok());
  const grpc::Status status = Localize(full, &b);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_TRUE(a.success());
  EXPECT_TRUE(b.success());
  EXPECT_NEAR(a.camera_center().x(), b.camera_center().x(), 1e-3);
  EXPECT_NEAR(a.camera_center().y(), b.camera_center().y(), 1e-3);
  EXPECT_NEAR(a.camera_center().z(), b.camera_center().z(), 1e-3);
}

// Issue 13 (4): bytes that are not a LocalizeRequest got UNIMPLEMENTED with an empty message.
TEST_F(ServerTest, UnparseableUnaryRequestIsInvalidArgument) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  // Field 1 (model) as a length-delimited string claiming far more bytes than follow.
  const std::string garbage = std::string("\x0a\xff\xff\xff\x0f", 5) + "garbage";
  std::string reply;
  const grpc::Status status =
      testing::RawUnaryCall(channel_.get(), "/cpfloc.v1.Localization/Localize", garbage, &reply);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("cannot parse cpfloc.v1.LocalizeRequest"), std::string::npos)
      << status.error_message();
  // And the server goes on answering.
  v1::LocalizeResponse response;
  EXPECT_TRUE(Localize(testing::MakeLocalizeRequest(castle_->loaded_queries[0], "castle", "after"), &response).ok());
}

// The model-status and admin calls take their bytes raw too: garbage declaring a huge field is
// INVALID_ARGUMENT naming the message (gRPC's generated parse would first reserve up to 50 MB
// for the field), and well-formed calls still work on both listeners.
TEST_F(ServerTest, UnparseableStatusAndAdminRequestsAreInvalidArgument) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const std::string garbage = std::string("\x0a\xff\xff\xff\x0f", 5) + "garbage";
  auto admin_channel = testing::Connect(server_->admin_address());
  const struct {
    grpc::Channel* channel;
    const char* method;
    const char* message;
  } calls[] = {
      {channel_.get(), "/cpfloc.v1.Localization/GetModelStatus", "cpfloc.v1.GetModelStatusRequest"},
      {channel_.get(), "/cpfloc.v1.Localization/ListModels", "cpfloc.v1.ListModelsRequest"},
      {admin_channel.get(), "/cpfloc.v1.ModelAdmin/LoadModel", "cpfloc.v1.LoadModelRequest"},
      {admin_channel.get(), "/cpfloc.v1.ModelAdmin/UnloadModel", "cpfloc.v1.UnloadModelRequest"},
      {admin_channel.get(), "/cpfloc.v1.ModelAdmin/ReloadModel", "cpfloc.v1.ReloadModelRequest"},
      {admin_channel.get(), "/cpfloc.v1.ModelAdmin/ListModels", "cpfloc.v1.ListModelsRequest"},
  };
  for (const auto& call : calls) {
    std::string reply;
    const grpc::Status status = testing::RawUnaryCall(call.channel, call.method, garbage, &reply);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << call.method;
    EXPECT_NE(status.error_message().find(std::string("cannot parse ") + call.message), std::string::npos)
        << call.method << ": " << status.error_message();
  }
  // Well-formed bytes through the same raw path, then the typed stubs.
  v1::GetModelStatusRequest status_request;
  status_request.set_model("castle");
  std::string reply;
  ASSERT_TRUE(testing::RawUnaryCall(channel_.get(), "/cpfloc.v1.Localization/GetModelStatus",
                                    status_request.SerializeAsString(), &reply)
                  .ok());
  v1::ModelStatus model_status;
  ASSERT_TRUE(model_status.ParseFromString(reply));
  EXPECT_EQ(model_status.name(), "castle");
  EXPECT_TRUE(model_status.path().empty());  // not an admin caller
  grpc::ClientContext context;
  v1::ListModelsResponse admin_list;
  ASSERT_TRUE(admin_->ListModels(&context, v1::ListModelsRequest(), &admin_list).ok());
  ASSERT_GE(admin_list.models_size(), 1);
  EXPECT_FALSE(admin_list.models(0).path().empty());  // the admin listener shows paths
}

// Issue 13 (2): a garbage frame ended LocalizeStream with OK, silently dropping the later frames
// (20 of 20 trials). It must end the stream with INVALID_ARGUMENT naming the frame.
TEST_F(ServerTest, GarbageStreamFrameEndsTheStreamWithInvalidArgument) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const std::string good =
      testing::MakeLocalizeRequest(castle_->loaded_queries[0], "castle", "good").SerializeAsString();
  const std::string garbage = std::string("\x0a\xff\xff\xff\x0f", 5) + "garbage";
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<std::string> responses;
    const grpc::Status status = testing::RawBidi(channel_.get(), "/cpfloc.v1.Localization/LocalizeStream",
                                                 {good, garbage, good}, &responses);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << "trial " << trial;
    EXPECT_NE(status.error_message().find("frame 2"), std::string::npos) << status.error_message();
    EXPECT_NE(status.error_message().find("cannot parse cpfloc.v1.LocalizeRequest"), std::string::npos)
        << status.error_message();
    ASSERT_EQ(responses.size(), 1u) << "trial " << trial;  // frame 1 answered, frame 3 never read
    v1::LocalizeResponse first;
    ASSERT_TRUE(first.ParseFromString(responses[0]));
    EXPECT_EQ(first.request_id(), "good");
  }
}

// Issue 13 (5): calls arriving while SIGTERM drains get UNAVAILABLE (retryable), never
// CANCELLED; an idle stream is ended with UNAVAILABLE at once, and the server stops as soon as
// the work in flight is done instead of waiting out the grace period for idle clients.
TEST_F(ServerTest, DrainAnswersUnavailableAndStopsOnceTheWorkIsDone) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  ServerConfig config = BaseConfig(*castle_);
  config.workers = 1;
  auto server = LocalizationServer::Start(config);
  ASSERT_TRUE(server.ok()) << server.status().ToString();
  auto channel = testing::Connect((*server)->address());
  auto stub = v1::Localization::NewStub(channel);
  // An idle stream (nothing sent) and an idle connection (one answered call).
  grpc::ClientContext idle_context;
  idle_context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  auto idle_stream = stub->LocalizeStream(&idle_context);
  v1::ListModelsResponse list;
  grpc::ClientContext list_context;
  ASSERT_TRUE(stub->ListModels(&list_context, v1::ListModelsRequest(), &list).ok());
  // Work in flight: a queue behind the one worker.
  std::vector<v1::LocalizeRequest> queued;
  for (int i = 0; i < 12; ++i) {
    queued.push_back(testing::MakeLocalizeRequest(castle_->loaded_queries[i % 6], "castle", std::to_string(i)));
  }
  std::vector<grpc::Status> queued_statuses;
  std::thread burst([&] { queued_statuses = Burst(stub.get(), queued, std::chrono::seconds(30)); });
  for (int i = 0; i < 2000 && (*server)->metrics().RequestCount("castle", "OK") == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const auto grace = std::chrono::seconds(60);
  Timer timer;
  std::thread shutdown([&] { (*server)->Shutdown(grace); });
  // Calls sent while it drains: each gets UNAVAILABLE (from the draining service, or refused
  // once the port is closed), none CANCELLED.
  std::vector<grpc::Status> late;
  auto late_channel = testing::Connect((*server)->address());
  auto late_stub = v1::Localization::NewStub(late_channel);
  for (int i = 0; i < 20; ++i) {
    v1::LocalizeResponse response;
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    late.push_back(late_stub->Localize(&context, queued[0], &response));
  }
  shutdown.join();
  const double shutdown_seconds = timer.ElapsedMs() / 1000.0;
  burst.join();
  // The idle stream was ended by the server with UNAVAILABLE.
  v1::LocalizeResponse unused;
  EXPECT_FALSE(idle_stream->Read(&unused));
  const grpc::Status idle_status = idle_stream->Finish();
  EXPECT_EQ(idle_status.error_code(), grpc::StatusCode::UNAVAILABLE) << idle_status.error_message();
  size_t unavailable = 0;
  for (const grpc::Status& s : late) {
    // OK: a call that reached the service before the drain began.
    EXPECT_TRUE(s.ok() || s.error_code() == grpc::StatusCode::UNAVAILABLE)
        << s.error_code() << " " << s.error_message();
    unavailable += s.error_code() == grpc::StatusCode::UNAVAILABLE ? 1 : 0;
  }
  EXPECT_GT(unavailable, 0u);
  // The queued work was completed, not cancelled.
  size_t completed = 0;
  for (const grpc::Status& s : queued_statuses) {
    EXPECT_TRUE(s.ok() || s.error_code() == grpc::StatusCode::UNAVAILABLE) << s.error_message();
    completed += s.ok() ? 1 : 0;
  }
  EXPECT_GT(completed, 0u);
  // Done once the queue was: far inside the 60 s grace that the idle stream used to hold it for.
  EXPECT_LT(shutdown_seconds, 30.0);
}

// Issue 13 item 5: calls that keep arriving while the server stops (clients on loopback calling
// back to back, through SIGTERM's drain and gRPC's own shutdown) are answered UNAVAILABLE, which
// clients retry; none is CANCELLED. Bounded: 6 servers, each stopped after its first answers.
TEST(ServerShutdown, CallsArrivingAsItStopsGetUnavailableNeverCancelled) {
  std::map<grpc::StatusCode, size_t> codes;
  std::string other;
  for (int round = 0; round < 6; ++round) {
    ServerConfig config;
    config.listen_address = "127.0.0.1:0";
    config.workers = 1;
    auto server = LocalizationServer::Start(config);
    ASSERT_TRUE(server.ok()) << server.status().ToString();
    std::atomic<bool> stop{false};
    std::atomic<size_t> answered{0};
    std::mutex mutex;
    std::vector<std::thread> clients;
    for (int c = 0; c < 4; ++c) {
      clients.emplace_back([&, address = (*server)->address()] {
        auto stub = v1::Localization::NewStub(testing::Connect(address));
        v1::LocalizeRequest request;
        request.set_model("absent");  // NOT_FOUND at once while serving
        while (!stop.load()) {
          grpc::ClientContext context;
          context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
          v1::LocalizeResponse response;
          const grpc::Status status = stub->Localize(&context, request, &response);
          ++answered;
          std::lock_guard lock(mutex);
          ++codes[status.error_code()];
          if (status.error_code() != grpc::StatusCode::NOT_FOUND && status.error_code() != grpc::StatusCode::UNAVAILABLE) {
            other = std::to_string(status.error_code()) + " " + status.error_message();
          }
        }
      });
    }
    for (int i = 0; i < 2000 && answered.load() < 20; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    (*server)->Shutdown(std::chrono::seconds(2));
    stop = true;
    for (std::thread& client : clients) client.join();
  }
  size_t unexpected = 0;
  for (const auto& [code, count] : codes) {
    if (code != grpc::StatusCode::NOT_FOUND && code != grpc::StatusCode::UNAVAILABLE) unexpected += count;
  }
  // Only NOT_FOUND (served) and UNAVAILABLE (stopping); before the fix 4-8 were CANCELLED.
  EXPECT_EQ(unexpected, 0u) << "CANCELLED: " << codes[grpc::StatusCode::CANCELLED] << "; last: " << other;
  EXPECT_GT(codes[grpc::StatusCode::UNAVAILABLE], 0u);
  EXPECT_GT(codes[grpc::StatusCode::NOT_FOUND], 0u);
}

// Issue 13 (faults): a served model file written in place (not replaced by a rename) is refused
// while it is written, and opened again (validated) when its writer closes it.
TEST_F(ServerTest, ModelFileWrittenInPlaceIsRefusedThenRevalidated) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  // Inside the folder ModelAdmin may load from (admin.allowed_roots).
  const std::string path = castle_->directory + "/copy-in-place.cpfm";
  std::filesystem::remove(path);
  std::filesystem::copy_file(castle_->castle_path, path);
  v1::ModelStatus loaded;
  {
    grpc::ClientContext context;
    v1::LoadModelRequest load;
    load.set_name("copy");
    load.set_path(path);
    ASSERT_TRUE(admin_->LoadModel(&context, load, &loaded).ok());
  }
  const v1::LocalizeRequest request = testing::MakeLocalizeRequest(castle_->loaded_queries[0], "copy", "c");
  v1::LocalizeResponse response;
  ASSERT_TRUE(Localize(request, &response).ok());
  auto state = [&] {
    auto info = server_->models().Get("copy");
    return info.ok() ? info->state : ModelState::kUnloading;
  };
  auto wait_for = [&](auto predicate) {
    for (int i = 0; i < 1000 && !predicate(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return predicate();
  };
  // Rewrite the first 4 KB in place with the same bytes: the file stays valid.
  std::string head(4096, '\0');
  {
    std::ifstream in(path, std::ios::binary);
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
  }
  const int fd = ::open(path.c_str(), O_WRONLY);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::pwrite(fd, head.data(), head.size(), 0), static_cast<ssize_t>(head.size()));
  EXPECT_TRUE(wait_for([&] { return !server_->models().Acquire("copy").ok(); })) << "not refused while written";
  EXPECT_EQ(Localize(request, &response).error_code(), grpc::StatusCode::NOT_FOUND);
  ::close(fd);
  EXPECT_TRUE(wait_for([&] { return state() == ModelState::kReady; })) << "not served again after close";
  EXPECT_TRUE(Localize(request, &response).ok());
  // Damage it in place: refused, then listed FAILED with the validation error after close.
  const int damage = ::open(path.c_str(), O_WRONLY);
  ASSERT_GE(damage, 0);
  const std::string junk(64, '\x5a');
  ASSERT_EQ(::pwrite(damage, junk.data(), junk.size(), 1 << 20), static_cast<ssize_t>(junk.size()));
  ::close(damage);
  // A model loaded through ModelAdmin that fails validation is forgotten, not listed as failed
  // (only config models are kept as failed entries, bounded by limits.max_failed_models).
  EXPECT_TRUE(wait_for([&] { return !server_->models().Get("copy").ok(); }));
  EXPECT_EQ(Localize(request, &response).error_code(), grpc::StatusCode::NOT_FOUND);
  // The other models were never touched.
  EXPECT_TRUE(Localize(testing::MakeLocalizeRequest(castle_->loaded_queries[0], "castle", "x"), &response).ok());
  std::filesystem::remove(path);
}

// Issue 14: a proxy routes by the call's x-cpfloc-model metadata; a request whose model differs
// from it is refused (it reached this replica for another map), unary, status and every frame of
// a stream. Without the metadata nothing changes.
TEST_F(ServerTest, RoutingMetadataMustNameTheRequestsModel) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const auto request = testing::MakeLocalizeRequest(castle_->loaded_queries[0], "castle", "routed");
  auto localize_routed = [&](const std::string& routed, v1::LocalizeResponse* response) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    context.AddMetadata("x-cpfloc-model", routed);
    return stub_->Localize(&context, request, response);
  };
  v1::LocalizeResponse response;
  ASSERT_TRUE(localize_routed("castle", &response).ok());
  EXPECT_EQ(response.model(), "castle");
  const grpc::Status mismatched = localize_routed("castle_alt", &response);
  EXPECT_EQ(mismatched.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(mismatched.error_message().find("x-cpfloc-model metadata is 'castle_alt' but the request's model is "
                                            "'castle'"),
            std::string::npos)
      << mismatched.error_message();
  {
    grpc::ClientContext context;
    context.AddMetadata("x-cpfloc-model", "castle_alt");
    v1::GetModelStatusRequest status_request;
    status_request.set_model("castle");
    v1::ModelStatus status;
    EXPECT_EQ(stub_->GetModelStatus(&context, status_request, &status).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
  }
  // A stream routed as castle: its castle frame is answered, a castle_alt frame ends it.
  grpc::ClientContext stream_context;
  stream_context.AddMetadata("x-cpfloc-model", "castle");
  auto stream = stub_->LocalizeStream(&stream_context);
  ASSERT_TRUE(stream->Write(request));
  ASSERT_TRUE(stream->Read(&response));
  EXPECT_EQ(response.model(), "castle");
  auto other = request;
  other.set_model("castle_alt");
  stream->Write(other);
  stream->WritesDone();
  EXPECT_FALSE(stream->Read(&response));
  const grpc::Status ended = stream->Finish();
  EXPECT_EQ(ended.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(ended.error_message().find("'castle_alt'"), std::string::npos) << ended.error_message();
}

// /healthz: the process serves. /readyz: every configured model READY (503 naming the ones that
// are not), no longer once the server drains; a model being unloaded is not configured.
TEST_F(ServerTest, ReadyzNeedsEveryConfiguredModelReady) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const std::string& metrics = server_->metrics_address();
  EXPECT_NE(testing::HttpGet(metrics, "/readyz").find("200 OK"), std::string::npos);
  EXPECT_NE(testing::HttpGet(metrics, "/healthz").find("200 OK"), std::string::npos);
  // A config model whose file is damaged is FAILED: not ready, naming it and its error.
  const std::string broken = castle_->directory + "/readyz-broken.cpfm";
  {
    std::ofstream out(broken, std::ios::binary);
    out << "not a model";
  }
  ServerConfig config = BaseConfig(*castle_);
  config.models.push_back({"broken", "1", broken});
  ASSERT_FALSE(server_->ApplyConfig(config).ok());
  std::string ready = testing::HttpGet(metrics, "/readyz");
  EXPECT_NE(ready.find("503 Service Unavailable"), std::string::npos) << ready;
  EXPECT_NE(ready.find("model 'broken' is FAILED: "), std::string::npos) << "[" << ready << "]";
  EXPECT_NE(testing::HttpGet(metrics, "/healthz").find("200 OK"), std::string::npos);
  // Removed from the config again: ready.
  ASSERT_TRUE(server_->ApplyConfig(BaseConfig(*castle_)).ok());
  EXPECT_NE(testing::HttpGet(metrics, "/readyz").find("200 OK"), std::string::npos);
  std::filesystem::remove(broken);
  // No model at all: not ready.
  config.models.clear();
  ASSERT_TRUE(server_->ApplyConfig(config).ok());
  ready = testing::HttpGet(metrics, "/readyz");
  EXPECT_NE(ready.find("503"), std::string::npos) << ready;
  EXPECT_NE(ready.find("no model is configured"), std::string::npos) << ready;
  ASSERT_TRUE(server_->ApplyConfig(BaseConfig(*castle_)).ok());
  // Draining (SIGTERM): not ready while the drain waits for calls to stop arriving (>= 500 ms).
  std::thread stopper([&] { server_->Shutdown(std::chrono::seconds(5)); });
  bool saw_draining = false;
  for (int i = 0; i < 500 && !saw_draining; ++i) {
    const std::string answer = testing::HttpGet(metrics, "/readyz");
    if (answer.empty()) break;  // the metrics listener has stopped
    saw_draining = answer.find("503") != std::string::npos && answer.find("shutting down") != std::string::npos;
    if (!saw_draining) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  stopper.join();
  EXPECT_TRUE(saw_draining);
}

}  // namespace
}  // namespace cpfloc::server
