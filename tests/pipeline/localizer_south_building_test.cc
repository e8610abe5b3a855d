// End to end on the real south_building queries (32 held-out photographs of a building with
// repeated brick and windows, COLMAP reference poses in nominal metres; dataset README).
#include <gtest/gtest.h>

#include "pipeline/castle_test_data.h"
#include "test_support/datasets.h"

namespace cpfloc::testing {
namespace {

// The bar: every query within (0.25 m, 2 deg). Measured (docs/BENCHMARKS.md): known
// focal median 0.25 cm / max 1.12 cm, unknown focal median 1.27 cm / max 3.81 cm, focal
// 1330.0-1336.5 px against the list's 1332.65 (<= 0.29 %). The median bar is the castle's 5 cm
// (the reference poses themselves are defined to a few nominal cm: README "Verification"), the
// max and focal bars are about 2.6x and 3.4x the worst measured.
constexpr double kMaxPositionErrorM = 0.25;
constexpr double kMaxRotationErrorDeg = 2.0;
constexpr double kMaxMedianPositionErrorM = 0.05;
constexpr double kMaxWorstPositionErrorM = 0.10;
constexpr double kMaxFocalRelativeError = 0.01;

class SouthBuildingTest : public ::testing::Test {
 protected:
  void SetUp() override {
    CPFLOC_REQUIRE_DATASET(dir, kSouthBuildingDataset);
    const MapModel* map = GetMapModel("south_building", {dir});
    ASSERT_NE(map, nullptr);
    auto localizer = Localizer::Create(map->model);
    ASSERT_TRUE(localizer.ok()) << localizer.status().ToString();
    localizer_ = std::move(localizer).value();
    queries_ = LoadQuerySet(dir);
    ASSERT_EQ(queries_.size(), 32u);
    references_ = LoadReferencePoses(dir);
    ASSERT_EQ(references_.size(), 32u);
  }

  void ExpectAllWithinBounds(const std::vector<LocalizationResult>& results,
                             const std::vector<PoseError>& errors) const {
    ASSERT_EQ(results.size(), queries_.size());
    std::vector<double> positions;
    for (size_t i = 0; i < queries_.size(); ++i) {
      EXPECT_TRUE(results[i].success) << queries_[i].entry.name << ": " << results[i].failure_reason;
      EXPECT_GE(results[i].num_inliers, localizer_->options().pose.min_inliers) << queries_[i].entry.name;
      EXPECT_LE(errors[i].position_m, kMaxPositionErrorM) << queries_[i].entry.name;
      EXPECT_LE(errors[i].position_m, kMaxWorstPositionErrorM) << queries_[i].entry.name;
      EXPECT_LE(errors[i].rotation_deg, kMaxRotationErrorDeg) << queries_[i].entry.name;
      positions.push_back(errors[i].position_m);
    }
    EXPECT_LE(Median(positions), kMaxMedianPositionErrorM);
  }

  std::unique_ptr<Localizer> localizer_;
  std::vector<NamedQuery> queries_;
  std::map<std::string, ReferencePose> references_;
};

TEST_F(SouthBuildingTest, KnownFocalLocalizesEveryQueryWithinBounds) {
  LocalizerOptions options;
  options.focal_mode = FocalMode::kKnown;
  const auto results = LocalizeAll(*localizer_, queries_, options);
  const auto errors = EvaluateAndPrint("south_building, known focal", queries_, results, references_);
  ExpectAllWithinBounds(results, errors);
  for (const auto& r : results) EXPECT_TRUE(r.pose.focal_known);
}

TEST_F(SouthBuildingTest, UnknownFocalLocalizesEveryQueryWithinBoundsAndFocalWithin1Percent) {
  LocalizerOptions options;
  options.focal_mode = FocalMode::kUnknown;
  const auto results = LocalizeAll(*localizer_, queries_, options);
  const auto errors = EvaluateAndPrint("south_building, unknown focal", queries_, results, references_);
  ExpectAllWithinBounds(results, errors);
  for (size_t i = 0; i < queries_.size(); ++i) {
    ASSERT_TRUE(queries_[i].query.intrinsics.has_value()) << queries_[i].entry.name;
    const double list_focal = queries_[i].query.intrinsics->params.at(0);
    EXPECT_NEAR(results[i].focal_length, list_focal, kMaxFocalRelativeError * list_focal)
        << queries_[i].entry.name;
    EXPECT_FALSE(results[i].pose.focal_known);
  }
}

}  // namespace
}  // namespace cpfloc::testing
