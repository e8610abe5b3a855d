#include "server/model_manager.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "server/castle_models.h"
#include "test_support/datasets.h"

namespace cpfloc::server {
namespace {

ModelLoader MakeLoader() {
  ModelLoaderOptions options;
  options.open.verify_checksums = false;
  return ModelLoader(options);
}

TEST(ModelManager, LoadAcquireAndErrors) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const auto& castle = testing::GetCastleModels(dataset);
  ASSERT_TRUE(castle.error.empty()) << castle.error;
  ModelManager manager(MakeLoader());
  ASSERT_TRUE(manager.Load({"castle", "1", castle.castle_path}).ok());
  EXPECT_EQ(manager.Load({"castle", "2", castle.castle_path}).code(), StatusCode::kAlreadyExists);
  EXPECT_EQ(manager.Load({"bad name", "1", castle.castle_path}).code(), StatusCode::kInvalidArgument);
  const Status missing = manager.Load({"missing", "1", castle.directory + "/nope.cpfm"});
  EXPECT_EQ(missing.code(), StatusCode::kNotFound);
  auto info = manager.Get("missing");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->state, ModelState::kFailed);
  EXPECT_NE(info->error.find("nope.cpfm"), std::string::npos);
  // Known but unusable: not NOT_FOUND (the name is right), FAILED_PRECONDITION with the cause.
  const Status failed = manager.Acquire("missing").status();
  EXPECT_EQ(failed.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(failed.message().find("nope.cpfm"), std::string::npos) << failed.message();

  auto handle = manager.Acquire("castle");
  ASSERT_TRUE(handle.ok());
  EXPECT_EQ((*handle)->model->num_points(), 14454u);
  EXPECT_TRUE(manager.Acquire("castle", "1").ok());
  EXPECT_EQ(manager.Acquire("castle", "2").status().code(), StatusCode::kNotFound);
  EXPECT_EQ(manager.Acquire("nothing").status().code(), StatusCode::kNotFound);
  EXPECT_EQ(manager.Get("castle")->requests_in_flight, 1u);
  EXPECT_EQ(manager.num_ready(), 1u);
}

TEST(ModelManager, ReloadSwapsOnlyAfterTheNewVersionIsOpenAndReleasesTheOld) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const auto& castle = testing::GetCastleModels(dataset);
  ASSERT_TRUE(castle.error.empty()) << castle.error;
  ModelManager manager(MakeLoader());
  ASSERT_TRUE(manager.Load({"castle", "1", castle.castle_path}).ok());
  auto old_handle = manager.Acquire("castle");
  ASSERT_TRUE(old_handle.ok());
  std::weak_ptr<const Model> old_model = (*old_handle)->model;

  // A failed reload keeps the old version serving.
  EXPECT_FALSE(manager.Reload("castle", castle.directory + "/nope.cpfm", "2").ok());
  EXPECT_EQ(manager.Acquire("castle").value()->spec.version, "1");

  ASSERT_TRUE(manager.Reload("castle", castle.castle_alt_path, "2").ok());
  EXPECT_EQ(manager.Acquire("castle").value()->spec.version, "2");
  // The request in flight still uses version 1, whose mapping is alive until it lets go.
  EXPECT_EQ((*old_handle)->spec.version, "1");
  EXPECT_FALSE(old_model.expired());
  old_handle = Status(StatusCode::kCancelled, "released");
  EXPECT_TRUE(old_model.expired());
  EXPECT_EQ(manager.Reload("nothing", "", "").code(), StatusCode::kNotFound);
}

TEST(ModelManager, UnloadWaitsForRequestsInFlight) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const auto& castle = testing::GetCastleModels(dataset);
  ASSERT_TRUE(castle.error.empty()) << castle.error;
  ModelManager manager(MakeLoader());
  ASSERT_TRUE(manager.Load({"castle", "1", castle.castle_path}).ok());
  auto handle = manager.Acquire("castle");
  ASSERT_TRUE(handle.ok());
  std::weak_ptr<const Model> model = (*handle)->model;
  std::atomic<bool> released{false};
  std::thread request([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    released = true;
    handle = Status(StatusCode::kCancelled, "released");
  });
  auto drained = manager.Unload("castle", std::chrono::seconds(10));
  request.join();
  ASSERT_TRUE(drained.ok());
  EXPECT_TRUE(*drained);
  EXPECT_TRUE(released.load());  // Unload returned only after the request let go
  EXPECT_TRUE(model.expired());
  EXPECT_EQ(manager.Acquire("castle").status().code(), StatusCode::kNotFound);
  EXPECT_EQ(manager.Unload("castle", std::chrono::seconds(1)).status().code(), StatusCode::kNotFound);
}

TEST(ModelManager, ApplyLoadsReloadsAndUnloads) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const auto& castle = testing::GetCastleModels(dataset);
  ASSERT_TRUE(castle.error.empty()) << castle.error;
  ModelManager manager(MakeLoader());
  std::vector<std::pair<std::string, bool>> events;
  manager.SetServingListener([&](const std::string& name, bool serving) { events.emplace_back(name, serving); });
  ASSERT_TRUE(manager.Apply({{"a", "1", castle.castle_path}, {"b", "1", castle.castle_path}},
                            std::chrono::seconds(1)).ok());
  EXPECT_EQ(manager.num_ready(), 2u);
  ASSERT_TRUE(manager.Apply({{"a", "2", castle.castle_alt_path}}, std::chrono::seconds(1)).ok());
  EXPECT_EQ(manager.List().size(), 1u);
  EXPECT_EQ(manager.Acquire("a").value()->spec.version, "2");
  EXPECT_EQ(manager.Acquire("b").status().code(), StatusCode::kNotFound);
  const std::vector<std::pair<std::string, bool>> expected = {{"a", true}, {"b", true}, {"b", false}};
  EXPECT_EQ(events, expected);
}

}  // namespace
}  // namespace cpfloc::server
