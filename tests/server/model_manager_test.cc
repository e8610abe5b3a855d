#include "server/model_manager.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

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

TEST(ModelManager, ConcurrentReloadsOfOneModelWaitForEachOtherInsteadOfFailing) {
  // An admin ReloadModel racing a SIGHUP reload of the same model used to get
  // FAILED_PRECONDITION "already reloading" (8 of 853 in the 30-minute soak). Each reload now
  // waits for the one running, then loads the file again.
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const auto& castle = testing::GetCastleModels(dataset);
  ASSERT_TRUE(castle.error.empty()) << castle.error;
  ModelManager manager(MakeLoader());
  ASSERT_TRUE(manager.Load({"castle", "1", castle.castle_path}).ok());
  constexpr int kThreads = 3;
  constexpr int kReloadsPerThread = 8;
  std::atomic<int> failures{0};
  std::string first_failure;
  std::mutex failure_mutex;
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kReloadsPerThread; ++i) {
        const std::string version = std::to_string(2 + t * kReloadsPerThread + i);
        const Status status = manager.Reload("castle", t % 2 ? castle.castle_alt_path : "", version);
        if (!status.ok() && failures.fetch_add(1) == 0) {
          std::lock_guard lock(failure_mutex);
          first_failure = status.ToString();
        }
      }
    });
  }
  for (auto& thread : threads) thread.join();
  EXPECT_EQ(failures.load(), 0) << first_failure;
  auto info = manager.Get("castle");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->state, ModelState::kReady);
  EXPECT_TRUE(manager.Acquire("castle").ok());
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

TEST(ModelManager, LimitsOnModelsBytesAndFailedEntries) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const auto& castle = testing::GetCastleModels(dataset);
  ASSERT_TRUE(castle.error.empty()) << castle.error;
  const uint64_t castle_bytes = std::filesystem::file_size(castle.castle_path);
  ModelLoaderOptions options;
  options.open.verify_checksums = false;
  options.budget = MappedBytesBudget::Create(castle_bytes * 5 / 2);  // two castles, not three
  auto roots = ModelRoots::Resolve({castle.directory});
  ASSERT_TRUE(roots.ok());
  options.admin_roots = *roots;
  ModelManager manager(ModelLoader(options), ModelLimits{.max_models = 2, .max_failed_models = 1});
  ASSERT_TRUE(manager.Load({"a", "1", castle.castle_path}).ok());
  ASSERT_TRUE(manager.Load({"b", "1", castle.castle_path, ModelOrigin::kAdmin}).ok());
  EXPECT_EQ(options.budget->used(), 2 * castle_bytes);

  const Status third = manager.Load({"c", "1", castle.castle_path, ModelOrigin::kAdmin});
  EXPECT_EQ(third.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(third.message().find("2 models are hosted; the limit (limits.max_models) is 2"), std::string::npos)
      << third.message();
  EXPECT_FALSE(manager.Get("c").ok()) << "a refused ModelAdmin load leaves no entry";

  // A reload needs both versions mapped: 3 castles do not fit; the old version keeps serving.
  const Status reload = manager.Reload("b", "", "");
  EXPECT_EQ(reload.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(reload.message().find("limits.max_mapped_bytes"), std::string::npos) << reload.message();
  EXPECT_TRUE(manager.Acquire("b").ok());
  ASSERT_TRUE(manager.Unload("a", std::chrono::seconds(5)).ok());
  EXPECT_EQ(options.budget->used(), castle_bytes);
  EXPECT_TRUE(manager.Reload("b", "", "2").ok());
  EXPECT_EQ(options.budget->used(), castle_bytes);  // the old version released its share

  // Failed loads: a ModelAdmin one is forgotten, config ones are listed up to max_failed_models.
  EXPECT_FALSE(manager.Load({"x", "1", castle.directory + "/nope.cpfm", ModelOrigin::kAdmin}).ok());
  EXPECT_FALSE(manager.Get("x").ok());
  EXPECT_FALSE(manager.Load({"y", "1", castle.directory + "/nope.cpfm"}).ok());
  EXPECT_EQ(manager.Get("y")->state, ModelState::kFailed);
  EXPECT_FALSE(manager.Load({"z", "1", castle.directory + "/nope.cpfm"}).ok());
  EXPECT_FALSE(manager.Get("z").ok()) << "only max_failed_models failed entries are kept";
  EXPECT_EQ(manager.List().size(), 2u);  // b and y

  // A ModelAdmin path outside the roots, and bad labels.
  EXPECT_EQ(manager.Load({"w", "1", "/etc/hostname", ModelOrigin::kAdmin}).code(), StatusCode::kPermissionDenied);
  EXPECT_EQ(manager.Load({"w", std::string(200, '1'), castle.castle_path}).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(manager.Reload("b", "", "bad\nversion").code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace cpfloc::server
