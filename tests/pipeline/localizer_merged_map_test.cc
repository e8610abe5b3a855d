// A map made of several reconstructions (castle + fountain, `cpfloc build --sparse A ... --sparse
// B ...`) localizes the castle queries where the castle-alone map does: the castle keeps its
// frame, so its reference poses hold, and the fountain queries localize at their reference
// poses moved by the fountain's recorded offset.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "pipeline/castle_test_data.h"
#include "test_support/datasets.h"

namespace cpfloc::testing {
namespace {

// Measured (castle queries, 2026-12-16): the two models' poses differ by at most 0.61 cm /
// 0.010 deg with a known focal and 3.1 cm / 0.013 deg with an unknown one (the merged model
// trains its own vocabulary, so the matches differ a little; the unknown focal couples depth and
// focal). The known-focal bar is the 1 cm.
constexpr double kMaxKnownFocalCentreDifferenceM = 0.01;
constexpr double kMaxUnknownFocalCentreDifferenceM = 0.05;
constexpr double kMaxRotationDifferenceDeg = 0.05;

struct PoseDifference {
  double centre_m = 0;
  double rotation_deg = 0;
};

PoseDifference Difference(const LocalizationResult& a, const LocalizationResult& b) {
  const double dot = std::min(1.0, std::abs(a.cam_from_world_rotation.normalized().coeffs().dot(
                                       b.cam_from_world_rotation.normalized().coeffs())));
  return {(a.camera_center - b.camera_center).norm(), 2.0 * std::acos(dot) * 180.0 / M_PI};
}

class MergedMapTest : public CastleTest {
 protected:
  void SetUp() override {
    CastleTest::SetUp();
    if (IsSkipped() || HasFatalFailure()) return;
    CPFLOC_REQUIRE_DATASET(fountain_dir, kFountainDataset);
    fountain_dir_ = fountain_dir;
    merged_ = GetMapModel("castle_fountain", {castle_dir_, fountain_dir_});
    ASSERT_NE(merged_, nullptr);
    auto localizer = Localizer::Create(merged_->model);
    ASSERT_TRUE(localizer.ok()) << localizer.status().ToString();
    merged_localizer_ = std::move(localizer).value();
  }

  std::string fountain_dir_;
  const MapModel* merged_ = nullptr;
  std::unique_ptr<Localizer> merged_localizer_;
};

TEST_F(MergedMapTest, CastleQueriesGetTheSamePoseAsInTheCastleAloneMap) {
  ASSERT_EQ(merged_->model->num_points(),
            castle_->model->num_points() + 6256u);  // the fountain map's points
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    const bool known = mode == FocalMode::kKnown;
    LocalizerOptions options;
    options.focal_mode = mode;
    const std::string label = known ? "known focal" : "unknown focal";
    const auto alone = LocalizeAll(*localizer_, queries_, options);
    const auto merged = LocalizeAll(*merged_localizer_, queries_, options);
    const auto errors = EvaluateAndPrint("castle queries, castle + fountain map, " + label,
                                         queries_, merged, references_);
    ASSERT_EQ(alone.size(), merged.size());
    for (size_t i = 0; i < queries_.size(); ++i) {
      const std::string& name = queries_[i].entry.name;
      ASSERT_TRUE(alone[i].success) << name << ": " << alone[i].failure_reason;
      ASSERT_TRUE(merged[i].success) << name << ": " << merged[i].failure_reason;
      // The reference poses of the first reconstruction stay valid in the merged map.
      EXPECT_LE(errors[i].position_m, 0.25) << name;
      EXPECT_LE(errors[i].rotation_deg, 2.0) << name;
      const PoseDifference d = Difference(alone[i], merged[i]);
      std::printf("  %s %s: poses differ by %.2f cm, %.4f deg\n", name.c_str(), label.c_str(),
                  100 * d.centre_m, d.rotation_deg);
      EXPECT_LE(d.centre_m, known ? kMaxKnownFocalCentreDifferenceM : kMaxUnknownFocalCentreDifferenceM)
          << name << " " << label;
      EXPECT_LE(d.rotation_deg, kMaxRotationDifferenceDeg) << name << " " << label;
      // The inliers are castle points (the first reconstruction's indices).
      for (uint32_t point : merged[i].inlier_point_ids) {
        ASSERT_LT(point, castle_->model->num_points()) << name;
      }
    }
  }
}

TEST_F(MergedMapTest, FountainQueriesLocalizeAtTheirReferenceMovedByTheRecordedOffset) {
  const auto metadata = nlohmann::json::parse(merged_->model->metadata_json());
  ASSERT_EQ(metadata["sources"].size(), 2u);
  const auto& offset_json = metadata["sources"][1]["offset"];
  const Eigen::Vector3d offset(offset_json[0].get<double>(), offset_json[1].get<double>(),
                               offset_json[2].get<double>());
  EXPECT_GT(offset.norm(), 1000.0);  // the default scene gap
  const auto queries = LoadQuerySet(fountain_dir_);
  ASSERT_EQ(queries.size(), 2u);
  // x_cam = R X + t in the fountain's frame; X' = X + offset in the map: t' = t - R offset.
  std::map<std::string, ReferencePose> moved = LoadReferencePoses(fountain_dir_);
  for (auto& [name, pose] : moved) {
    pose.cam_from_world_translation -= pose.cam_from_world_rotation * offset;
  }
  LocalizerOptions options;
  options.focal_mode = FocalMode::kKnown;
  const auto results = LocalizeAll(*merged_localizer_, queries, options);
  const auto errors = EvaluateAndPrint("fountain queries, castle + fountain map", queries, results, moved);
  for (size_t i = 0; i < queries.size(); ++i) {
    EXPECT_TRUE(results[i].success) << queries[i].entry.name << ": " << results[i].failure_reason;
    EXPECT_LE(errors[i].position_m, 0.25) << queries[i].entry.name;
    EXPECT_LE(errors[i].rotation_deg, 2.0) << queries[i].entry.name;
    for (uint32_t point : results[i].inlier_point_ids) {
      ASSERT_GE(point, castle_->model->num_points()) << queries[i].entry.name;
    }
  }
}

}  // namespace
}  // namespace cpfloc::testing
