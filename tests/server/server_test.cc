// The real server on 127.0.0.1 (ephemeral ports), in this process, hosting two castle models.
#include "server/localization_server.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "pipeline/localizer.h"
#include "server/castle_models.h"
#include "server/grpc_test_client.h"
#include "test_support/datasets.h"
#include "util/timer.h"

namespace cpfloc::server {
namespace {

using testing::GetCastleModels;

ServerConfig BaseConfig(const testing::CastleModels& castle) {
  ServerConfig config;
  config.listen_address = "127.0.0.1:0";
  config.metrics_listen_address = "127.0.0.1:0";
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
    admin_ = v1::ModelAdmin::NewStub(channel_);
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
      {"unknown camera model", [](auto* r) { r->mutable_intrinsics()->set_model("FISHEYE"); }, "intrinsics.model is 'FISHEYE'"},
      {"wrong parameter count", [](auto* r) { r->mutable_intrinsics()->mutable_params()->RemoveLast(); }, "intrinsics: camera SIMPLE_RADIAL: got 3 params, expected 4"},
      {"negative focal", [](auto* r) { r->mutable_intrinsics()->set_params(0, -5.0); }, "intrinsics"},
      {"NaN intrinsic", [](auto* r) { r->mutable_intrinsics()->set_params(3, std::nan("")); }, "not finite"},
      {"focal mode", [](auto* r) { r->mutable_overrides()->mutable_focal_mode()->set_value("guess"); }, "overrides.focal_mode is 'guess'"},
      {"known focal without intrinsics",
       [](auto* r) { r->clear_intrinsics(); r->mutable_overrides()->mutable_focal_mode()->set_value("known"); }, "intrinsics is not set"},
      {"iterations", [](auto* r) { r->mutable_overrides()->mutable_final_ransac_iterations()->set_value(1000000); }, "overrides.final_ransac_iterations is 1000000; must be in [1, 10000]"},
      {"aux iterations", [](auto* r) { r->mutable_overrides()->mutable_auxiliary_ransac_iterations()->set_value(0); }, "overrides.auxiliary_ransac_iterations is 0"},
      {"threshold", [](auto* r) { r->mutable_overrides()->mutable_final_inlier_threshold_px()->set_value(-1); }, "overrides.final_inlier_threshold_px"},
      {"geometry threshold", [](auto* r) { r->mutable_overrides()->mutable_geometry_filter_threshold_px()->set_value(1000); }, "overrides.geometry_filter_threshold_px"},
      {"min inliers", [](auto* r) { r->mutable_overrides()->mutable_min_inliers()->set_value(2); }, "overrides.min_inliers is 2; must be in [3, 1000]"},
      {"coarse probes", [](auto* r) { r->mutable_overrides()->mutable_coarse_probes()->set_value(64); }, "overrides.coarse_probes is 64"},
      {"unknown preset", [](auto* r) { r->mutable_overrides()->mutable_preset()->set_value("papers"); }, "overrides.preset: preset 'papers' is unknown; known presets: dubrovnik, robotcar, aachen, sf0, paper"},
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
  for (const char* expected : {"cpfloc.v1.Localization", "cpfloc.v1.ModelAdmin", "grpc.health.v1.Health"}) {
    EXPECT_NE(std::find(services.begin(), services.end(), expected), services.end()) << expected;
  }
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
  EXPECT_GT(testing::MetricValue(http, "cpfloc_process_resident_bytes"), 0);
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

  // Deadlines shorter than the queue wait: the queued work is skipped, not computed.
  (*server)->Shutdown(std::chrono::seconds(5));
  config.queue_limit = 32;
  server = LocalizationServer::Start(config);
  ASSERT_TRUE(server.ok());
  stub = v1::Localization::NewStub(testing::Connect((*server)->address()));
  size_t expired = 0;
  for (const auto& s : Burst(stub.get(), burst, std::chrono::milliseconds(25))) {
    expired += s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED ? 1 : 0;
    EXPECT_TRUE(s.ok() || s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) << s.error_message();
  }
  EXPECT_GT(expired, 0u);
  (*server)->Shutdown(std::chrono::seconds(5));  // waits for the workers: counters are final
  const uint64_t computed = (*server)->metrics().RequestCount("castle", "OK");
  const uint64_t skipped = (*server)->metrics().RequestCount("castle", "DEADLINE_EXCEEDED");
  EXPECT_GT(skipped, 0u);
  EXPECT_LT(computed, burst.size());
  // (Calls whose deadline passed before they even reached a handler are not counted at all.)
  EXPECT_LE(computed + skipped, burst.size());
}

}  // namespace
}  // namespace cpfloc::server
