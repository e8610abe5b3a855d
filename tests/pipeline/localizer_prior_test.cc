// Pose priors (issue 15) end to end on real data: a prior at a query's reference centre gives
// the same pose as no prior (castle-P30 and south_building, radius 20 m), a prior far off the
// map matches no image and falls back (or fails without the fallback), a prior excluding the
// true location rejects the true pose, and a model without the image-centre index (format
// version 1) refuses priors.
#include <gtest/gtest.h>

#include <filesystem>

#include "model/model_writer.h"
#include "pipeline/castle_test_data.h"
#include "test_support/datasets.h"

namespace cpfloc::testing {
namespace {

constexpr double kSamePoseM = 0.01;       // the bar: same poses within 1 cm
constexpr double kPriorRadiusM = 20.0;

Eigen::Vector3d Centre(const ReferencePose& reference) {
  return -(reference.cam_from_world_rotation.toRotationMatrix().transpose() *
           reference.cam_from_world_translation);
}

LocationPrior PriorAt(const Eigen::Vector3d& position, double radius) {
  LocationPrior prior;
  prior.position = {position.x(), position.y(), position.z()};
  prior.radius_m = radius;
  return prior;
}

// Each query with a prior at its reference centre: localized like without, within 1 cm, with
// the prior used and at least one image kept.
void ExpectSamePosesWithPriorAtReference(const Localizer& localizer, std::vector<NamedQuery> queries,
                                         const std::map<std::string, ReferencePose>& references) {
  const LocalizerOptions options = localizer.options();
  const auto without = LocalizeAll(localizer, queries, options);
  for (NamedQuery& q : queries) q.query.prior = PriorAt(Centre(references.at(q.entry.name)), kPriorRadiusM);
  const auto with = LocalizeAll(localizer, queries, options);
  ASSERT_EQ(with.size(), without.size());
  for (size_t i = 0; i < queries.size(); ++i) {
    const std::string& name = queries[i].entry.name;
    ASSERT_TRUE(without[i].success) << name << ": " << without[i].failure_reason;
    ASSERT_TRUE(with[i].success) << name << ": " << with[i].failure_reason;
    EXPECT_TRUE(with[i].prior.given) << name;
    EXPECT_TRUE(with[i].prior.used) << name;
    EXPECT_FALSE(with[i].prior.fell_back) << name;
    EXPECT_GT(with[i].prior.images_kept, 0u) << name;
    EXPECT_LE((with[i].camera_center - without[i].camera_center).norm(), kSamePoseM) << name;
    EXPECT_FALSE(without[i].prior.given);
  }
}

TEST_F(CastleTest, PriorAtTheReferenceCentreGivesTheSamePoses) {
  ASSERT_FALSE(castle_->model->image_centre_index().empty());
  ExpectSamePosesWithPriorAtReference(*localizer_, queries_, references_);
}

// With prior.hamming_slack from the first attempt (slack_on_failure_only = false), step 2's tau
// widens inside the prior's region as far as the region's matches stay within the map's count
// at tau: every match at tau is kept, the extra ones are of region points. With the default
// (the slack only after a failure) a query that localizes at tau is matched as without it.
TEST_F(CastleTest, PriorWidensTheHammingThresholdWithinTheMapsBudget) {
  ASSERT_EQ(localizer_->options().prior.hamming_slack, 8u);
  ASSERT_TRUE(localizer_->options().prior.slack_on_failure_only);
  LocalizerOptions slack = localizer_->options();
  slack.prior.slack_on_failure_only = false;
  ASSERT_TRUE(slack.Validate().ok());
  size_t widened = 0;
  for (const NamedQuery& named : queries_) {
    SCOPED_TRACE(named.entry.name);
    const auto global = localizer_->Localize(named.query.view(), slack);
    ASSERT_TRUE(global.ok() && global->success);
    EXPECT_EQ(global->cascade.prior_hamming_threshold, 19u);  // no prior: tau
    NamedQuery q = named;
    q.query.prior = PriorAt(Centre(references_.at(q.entry.name)), 20.0);
    const auto prior = localizer_->Localize(q.query.view(), slack);
    ASSERT_TRUE(prior.ok() && prior->success && prior->prior.used);
    ASSERT_GT(prior->prior.images_kept, 0u);
    EXPECT_FALSE(prior->prior.slack_retry);  // widened in its only attempt
    EXPECT_GE(prior->cascade.prior_hamming_threshold, 19u);
    EXPECT_LE(prior->cascade.prior_hamming_threshold, 27u);
    EXPECT_GE(prior->cascade.num_matches, global->cascade.num_matches);
    // The region's extra matches never exceed the map's matches at tau.
    EXPECT_LE(prior->cascade.num_matches, 2 * global->cascade.num_matches);
    widened += prior->cascade.prior_hamming_threshold > 19;
    // The camera is where it was without the wider tau (within the prior tests' 1 cm).
    EXPECT_LT((prior->camera_center - global->camera_center).norm(), 0.01);

    const auto by_default = localizer_->Localize(q.query.view());  // localizes at tau: no retry
    ASSERT_TRUE(by_default.ok() && by_default->success);
    EXPECT_FALSE(by_default->prior.slack_retry);
    EXPECT_EQ(by_default->cascade.prior_hamming_threshold, 19u);
    EXPECT_EQ(by_default->cascade.num_matches, global->cascade.num_matches);
  }
  EXPECT_GT(widened, 0u) << "the prior (8 of castle's 24 images) never widened tau";
  slack.prior.hamming_slack = 129;
  const Status bad = slack.Validate();
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("prior.hamming_slack is 129"), std::string::npos) << bad.ToString();
}

// PriorOptions::region_matching: the restricted attempt matches only the region's points, so it
// holds fewer matches than the global search (castle's prior keeps 8 of 24 images) and still
// gives the camera where the global search does (the prior tests' 1 cm).
TEST_F(CastleTest, PriorRegionMatchingKeepsOnlyTheRegionsPoints) {
  ASSERT_FALSE(localizer_->options().prior.region_matching);  // off by default
  LocalizerOptions region = localizer_->options();
  region.prior.region_matching = true;
  size_t fewer = 0;
  for (const NamedQuery& named : queries_) {
    SCOPED_TRACE(named.entry.name);
    const auto global = localizer_->Localize(named.query.view(), region);
    ASSERT_TRUE(global.ok() && global->success);
    NamedQuery q = named;
    q.query.prior = PriorAt(Centre(references_.at(q.entry.name)), 20.0);
    const auto local = localizer_->Localize(q.query.view(), region);
    ASSERT_TRUE(local.ok() && local->success && local->prior.used) << local->failure_reason;
    EXPECT_LE(local->cascade.num_matches, global->cascade.num_matches);
    fewer += local->cascade.num_matches < global->cascade.num_matches ? 1 : 0;
    EXPECT_LT((local->camera_center - global->camera_center).norm(), 0.01);
    // Every final inlier is a point a kept image sees.
    const ImageCentreIndexView& index = castle_->model->image_centre_index();
    std::vector<uint8_t> allowed(castle_->model->num_images(), 0);
    const Eigen::Vector3d centre = Centre(references_.at(q.entry.name)) -
                                   Eigen::Vector3d(castle_->model->points().origin[0],
                                                   castle_->model->points().origin[1],
                                                   castle_->model->points().origin[2]);
    index.ForEachWithin(centre, 20.0, [&](uint32_t image) { allowed[image] = 1; });
    for (uint32_t point : local->inlier_point_ids) {
      bool seen = false;
      castle_->model->visibility().ForEachImage(point, [&](uint32_t image) { seen = seen || allowed[image]; });
      ASSERT_TRUE(seen) << "inlier point " << point << " is outside the prior's region";
    }
  }
  EXPECT_GT(fewer, 0u);
}

// The default order with a prior: the restricted attempt at tau, then (failed) again with the
// slack, then the global search; the answer says which ran and counts every attempt's time.
// An inlier bar no castle query reaches makes every attempt fail.
TEST_F(CastleTest, FailedPriorAttemptRetriesWithTheSlackBeforeTheGlobalSearch) {
  LocalizerOptions unreachable = localizer_->options();
  unreachable.pose.min_inliers = 100000;
  ASSERT_TRUE(unreachable.Validate().ok()) << unreachable.Validate().ToString();
  NamedQuery q = queries_.front();
  q.query.prior = PriorAt(Centre(references_.at(q.entry.name)), 20.0);
  // The query under `unreachable` changed by `change`.
  const auto localize = [&](auto&& change) {
    LocalizerOptions options = unreachable;
    change(options);
    EXPECT_TRUE(options.Validate().ok()) << options.Validate().ToString();
    const auto result = localizer_->Localize(q.query.view(), options);
    EXPECT_TRUE(result.ok()) << result.status().ToString();
    return result.ok() ? *result : LocalizationResult();
  };
  const LocalizationResult retried = localize([](LocalizerOptions&) {});
  EXPECT_FALSE(retried.success);
  EXPECT_TRUE(retried.prior.given);
  EXPECT_TRUE(retried.prior.slack_retry);
  EXPECT_TRUE(retried.prior.fell_back);
  EXPECT_EQ(retried.cascade.prior_hamming_threshold, 19u);  // the answer is the global search's
  EXPECT_GT(retried.prior.restricted_ms, 0.0);
  // The query's time: step 1 (once), the two failed restricted attempts and the global search.
  EXPECT_GE(retried.pose.total_ms, retried.prior.restricted_ms + retried.pose.quantization_ms +
                                       retried.pose.embedding_ms + retried.cascade.matching_ms);
  // No slack, or baseline voting (which keeps its own tau): nothing to retry with.
  for (const auto& no_slack : {+[](LocalizerOptions& o) { o.prior.hamming_slack = 0; },
                               +[](LocalizerOptions& o) { o.cascade.baseline_voting = true; }}) {
    const LocalizationResult single = localize(no_slack);
    EXPECT_TRUE(single.prior.given);
    EXPECT_FALSE(single.prior.slack_retry);
    EXPECT_TRUE(single.prior.fell_back);
  }
  // Without the fallback the answer is the widened attempt's.
  const LocalizationResult widened = localize([](LocalizerOptions& o) { o.prior.fallback_to_global = false; });
  EXPECT_TRUE(widened.prior.used && widened.prior.slack_retry);
  EXPECT_FALSE(widened.prior.fell_back);
  EXPECT_GT(widened.cascade.prior_hamming_threshold, 19u);
  EXPECT_LE(widened.cascade.prior_hamming_threshold, 27u);
}

TEST(SouthBuildingPriorTest, PriorAtTheReferenceCentreGivesTheSamePoses) {
  CPFLOC_REQUIRE_DATASET(dir, kSouthBuildingDataset);
  const MapModel* map = GetMapModel("south_building", {dir});
  ASSERT_NE(map, nullptr);
  auto localizer = Localizer::Create(map->model);
  ASSERT_TRUE(localizer.ok()) << localizer.status().ToString();
  ExpectSamePosesWithPriorAtReference(**localizer, LoadQuerySet(dir), LoadReferencePoses(dir));
}

TEST_F(CastleTest, PriorOffTheMapMatchesNoImageAndFallsBackToTheGlobalSearch) {
  NamedQuery q = queries_.front();
  const auto global = localizer_->Localize(q.query.view());
  ASSERT_TRUE(global.ok() && global->success);
  q.query.prior = PriorAt(Centre(references_.at(q.entry.name)) + Eigen::Vector3d(1e5, 0, 0), 50.0);
  const auto fallback = localizer_->Localize(q.query.view());
  ASSERT_TRUE(fallback.ok()) << fallback.status().ToString();
  EXPECT_TRUE(fallback->success) << fallback->failure_reason;
  EXPECT_TRUE(fallback->prior.matched_no_image);
  EXPECT_TRUE(fallback->prior.fell_back);
  EXPECT_FALSE(fallback->prior.used);
  EXPECT_EQ(fallback->prior.images_kept, 0u);
  EXPECT_NE(fallback->prior.restricted_failure.find("no map image"), std::string::npos)
      << fallback->prior.restricted_failure;
  EXPECT_LE((fallback->camera_center - global->camera_center).norm(), 1e-9);

  LocalizerOptions no_fallback = localizer_->options();
  no_fallback.prior.fallback_to_global = false;
  const auto refused = localizer_->Localize(q.query.view(), no_fallback);
  ASSERT_TRUE(refused.ok()) << refused.status().ToString();
  EXPECT_FALSE(refused->success);
  EXPECT_TRUE(refused->prior.matched_no_image);
  EXPECT_FALSE(refused->prior.fell_back);
  EXPECT_NE(refused->failure_reason.find("no map image"), std::string::npos) << refused->failure_reason;
  EXPECT_EQ(refused->pose.quantization_ms, 0.0);  // no attempt will run: step 1 is skipped
}

// A prior whose ball holds map images but not the camera: RANSAC may not return the true pose
// from the restricted attempt (it lies outside the ball); with the fallback the answer is the
// global one and says so.
TEST_F(CastleTest, PriorExcludingTheTrueCentreNeverReturnsAPoseOutsideIt) {
  const Model& model = *castle_->model;
  for (const NamedQuery& named : queries_) {
    NamedQuery q = named;
    const Eigen::Vector3d truth = Centre(references_.at(q.entry.name));
    // The map image centre farthest from the truth, with a ball that excludes the truth.
    Eigen::Vector3d far = truth;
    for (uint32_t i = 0; i < model.num_images(); ++i) {
      const Eigen::Vector3d c = model.image_centre_index().centre(i) +
                                Eigen::Vector3d(model.points().origin[0], model.points().origin[1],
                                                model.points().origin[2]);
      if ((c - truth).norm() > (far - truth).norm()) far = c;
    }
    const double radius = 0.5 * (far - truth).norm();
    ASSERT_GT(radius, 1.0) << q.entry.name;
    q.query.prior = PriorAt(far, radius);
    LocalizerOptions no_fallback = localizer_->options();
    no_fallback.prior.fallback_to_global = false;
    const auto restricted = localizer_->Localize(q.query.view(), no_fallback);
    ASSERT_TRUE(restricted.ok()) << restricted.status().ToString();
    EXPECT_GT(restricted->prior.images_kept, 0u) << q.entry.name;
    if (restricted->success) {
      EXPECT_LE((restricted->camera_center - far).norm(), radius + 1e-6) << q.entry.name;
    }
    const auto fallback = localizer_->Localize(q.query.view());
    ASSERT_TRUE(fallback.ok()) << fallback.status().ToString();
    if (!restricted->success) {
      EXPECT_TRUE(fallback->prior.fell_back) << q.entry.name;
      EXPECT_FALSE(fallback->prior.restricted_failure.empty()) << q.entry.name;
      EXPECT_TRUE(fallback->success) << q.entry.name << ": " << fallback->failure_reason;
      EXPECT_LE((fallback->camera_center - truth).norm(), 0.25) << q.entry.name;
    }
  }
}

TEST_F(CastleTest, ModelWithoutImageCentreIndexRefusesPriorsNamingTheFormat) {
  auto content = ReadModelContent(*castle_->model);
  ASSERT_TRUE(content.ok()) << content.status().ToString();
  const std::string path = ::testing::TempDir() + "/castle_v1_for_priors.cpfm";
  WriteModelOptions v1;
  v1.format_version = 1;
  ASSERT_TRUE(WriteModel(*content, path, v1).ok());
  auto old_model = Model::Open(path);
  ASSERT_TRUE(old_model.ok()) << old_model.status().ToString();
  EXPECT_EQ((*old_model)->format_version(), 1u);
  EXPECT_TRUE((*old_model)->image_centre_index().empty());
  auto localizer = Localizer::Create(*old_model);
  ASSERT_TRUE(localizer.ok());
  NamedQuery q = queries_.front();
  const auto without = (*localizer)->Localize(q.query.view());
  ASSERT_TRUE(without.ok() && without->success);  // an old model still serves queries
  q.query.prior = PriorAt(Centre(references_.at(q.entry.name)), 20.0);
  const auto refused = (*localizer)->Localize(q.query.view());
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.status().message().find("no image-centre index"), std::string::npos)
      << refused.status().message();
  EXPECT_NE(refused.status().message().find("format version 1"), std::string::npos);
  std::filesystem::remove(path);
}

TEST_F(CastleTest, MalformedPriorIsAnInvalidArgumentNamingTheField) {
  NamedQuery q = queries_.front();
  q.query.prior = PriorAt(Centre(references_.at(q.entry.name)), -1.0);
  const auto refused = localizer_->Localize(q.query.view());
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(refused.status().message().find("prior.radius_m"), std::string::npos)
      << refused.status().message();
}

}  // namespace
}  // namespace cpfloc::testing
