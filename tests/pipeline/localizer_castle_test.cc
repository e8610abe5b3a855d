// End to end on the real castle-P30 queries (and the castle-P19 queries against the same map):
// the localizer's poses against the datasets' reference poses.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "build/model_builder.h"
#include "pipeline/castle_test_data.h"
#include "test_support/datasets.h"

namespace cpfloc::testing {
namespace {

// The bars: every query within (0.25 m, 2 deg); median position error <= 5 cm, which
// is also the reference poses' own agreement with the independent Strecha GT (dataset README).
constexpr double kMaxPositionErrorM = 0.25;
constexpr double kMaxRotationErrorDeg = 2.0;
constexpr double kMaxMedianPositionErrorM = 0.05;
// The estimated focal must be within 2 % of the list's refined one.
constexpr double kMaxFocalRelativeError = 0.02;

LocalizerOptions WithFocalMode(FocalMode mode) {
  LocalizerOptions options;
  options.focal_mode = mode;
  return options;
}

std::vector<double> Positions(const std::vector<PoseError>& errors) {
  std::vector<double> positions;
  for (const auto& e : errors) positions.push_back(e.position_m);
  return positions;
}

void ExpectAllWithinBounds(const std::vector<NamedQuery>& queries,
                           const std::vector<LocalizationResult>& results,
                           const std::vector<PoseError>& errors) {
  ASSERT_EQ(results.size(), queries.size());
  for (size_t i = 0; i < queries.size(); ++i) {
    EXPECT_TRUE(results[i].success) << queries[i].entry.name << ": " << results[i].failure_reason;
    EXPECT_LE(errors[i].position_m, kMaxPositionErrorM) << queries[i].entry.name;
    EXPECT_LE(errors[i].rotation_deg, kMaxRotationErrorDeg) << queries[i].entry.name;
  }
}

void ExpectFocalsNearList(const std::vector<NamedQuery>& queries,
                          const std::vector<LocalizationResult>& results) {
  for (size_t i = 0; i < queries.size(); ++i) {
    ASSERT_TRUE(queries[i].query.intrinsics.has_value()) << queries[i].entry.name;
    const double list_focal = queries[i].query.intrinsics->params.at(0);
    EXPECT_NEAR(results[i].focal_length, list_focal, kMaxFocalRelativeError * list_focal)
        << queries[i].entry.name;
    EXPECT_FALSE(results[i].pose.focal_known);
  }
}

TEST_F(CastleTest, KnownFocalLocalizesEveryQueryWithinBoundsAndMedianWithin5cm) {
  const auto results = LocalizeAll(*localizer_, queries_, WithFocalMode(FocalMode::kKnown));
  const auto errors = EvaluateAndPrint("castle-P30, known focal", queries_, results, references_);
  ExpectAllWithinBounds(queries_, results, errors);
  for (const auto& r : results) {
    EXPECT_TRUE(r.pose.focal_known);
    EXPECT_GE(r.num_inliers, localizer_->options().pose.min_inliers);
  }
  EXPECT_LE(Median(Positions(errors)), kMaxMedianPositionErrorM);
}

TEST_F(CastleTest, UnknownFocalLocalizesEveryQueryWithinBoundsAndFocalWithin2Percent) {
  const auto results = LocalizeAll(*localizer_, queries_, WithFocalMode(FocalMode::kUnknown));
  const auto errors = EvaluateAndPrint("castle-P30, unknown focal", queries_, results, references_);
  ExpectAllWithinBounds(queries_, results, errors);
  ExpectFocalsNearList(queries_, results);
}

// Kept apart from the bounds test so that a miss of the 5 cm median bar is visible by name.
TEST_F(CastleTest, UnknownFocalMedianPositionErrorWithin5cm) {
  const auto results = LocalizeAll(*localizer_, queries_, WithFocalMode(FocalMode::kUnknown));
  const auto errors = EvaluateAndPrint("castle-P30, unknown focal", queries_, results, references_);
  EXPECT_LE(Median(Positions(errors)), kMaxMedianPositionErrorM);
}

// The image-centre principal point (only the image size is used, the paper's setting). The
// castle camera's principal point is (792.0, 524.6), 8-9 px from the centre (800, 533.5): about
// 0.35 deg of bias, i.e. decimetres at the scene's 10-35 m depths, so the 0.25 m bar is
// not this setting's; it must localize with the right rotation and focal. Errors are printed.
TEST_F(CastleTest, UnknownFocalWithImageCentreLocalizesEveryQuery) {
  LocalizerOptions options = WithFocalMode(FocalMode::kUnknown);
  options.principal_point = UnknownFocalPrincipalPoint::kImageCenter;
  const auto results = LocalizeAll(*localizer_, queries_, options);
  const auto errors =
      EvaluateAndPrint("castle-P30, unknown focal, image-centre principal point", queries_,
                       results, references_);
  for (size_t i = 0; i < queries_.size(); ++i) {
    EXPECT_TRUE(results[i].success) << queries_[i].entry.name << ": " << results[i].failure_reason;
    EXPECT_LE(errors[i].rotation_deg, kMaxRotationErrorDeg) << queries_[i].entry.name;
  }
  ExpectFocalsNearList(queries_, results);
}

// kAuto with intrinsics is the known-focal path.
TEST_F(CastleTest, AutoFocalWithIntrinsicsEqualsKnownFocal) {
  const auto known = LocalizeAll(*localizer_, queries_, WithFocalMode(FocalMode::kKnown));
  const auto automatic = LocalizeAll(*localizer_, queries_, WithFocalMode(FocalMode::kAuto));
  ASSERT_EQ(known.size(), automatic.size());
  for (size_t i = 0; i < known.size(); ++i) {
    EXPECT_TRUE(automatic[i].pose.focal_known);
    EXPECT_EQ(known[i].num_inliers, automatic[i].num_inliers);
    EXPECT_TRUE(known[i].cam_from_world_translation.isApprox(automatic[i].cam_from_world_translation));
  }
}

// The nine castle-P19 photographs against the unchanged castle-P30 map.
class CastleP19Test : public CastleTest {
 protected:
  void SetUp() override {
    CastleTest::SetUp();
    if (IsSkipped() || HasFatalFailure()) return;
    CPFLOC_REQUIRE_DATASET(p19_dir, kCastleP19Dataset);
    p19_queries_ = LoadQuerySet(p19_dir);
    ASSERT_EQ(p19_queries_.size(), 9u);
    p19_references_ = LoadReferencePoses(p19_dir);
    ASSERT_EQ(p19_references_.size(), 9u);
  }
  std::vector<NamedQuery> p19_queries_;
  std::map<std::string, ReferencePose> p19_references_;
};

TEST_F(CastleP19Test, KnownFocalLocalizesEveryQueryWithinBoundsAndMedianWithin5cm) {
  const auto results = LocalizeAll(*localizer_, p19_queries_, WithFocalMode(FocalMode::kKnown));
  const auto errors =
      EvaluateAndPrint("castle-P19 on P30, known focal", p19_queries_, results, p19_references_);
  ExpectAllWithinBounds(p19_queries_, results, errors);
  EXPECT_LE(Median(Positions(errors)), kMaxMedianPositionErrorM);
}

TEST_F(CastleP19Test, UnknownFocalLocalizesEveryQueryWithinBoundsAndFocalWithin2Percent) {
  const auto results = LocalizeAll(*localizer_, p19_queries_, WithFocalMode(FocalMode::kUnknown));
  const auto errors =
      EvaluateAndPrint("castle-P19 on P30, unknown focal", p19_queries_, results, p19_references_);
  ExpectAllWithinBounds(p19_queries_, results, errors);
  ExpectFocalsNearList(p19_queries_, results);
}

TEST_F(CastleP19Test, UnknownFocalMedianPositionErrorWithin5cm) {
  const auto results = LocalizeAll(*localizer_, p19_queries_, WithFocalMode(FocalMode::kUnknown));
  const auto errors =
      EvaluateAndPrint("castle-P19 on P30, unknown focal", p19_queries_, results, p19_references_);
  EXPECT_LE(Median(Positions(errors)), kMaxMedianPositionErrorM);
}

// A castle model built with integer centroids: its vocabulary is stored as u8 (format 3), the
// integral search is the default, and every query localizes within bounds in both focal modes
// with the same results from every quantizer search (the same words).
TEST_F(CastleTest, IntegerCentroidModelStoresBytesAndEverySearchAgrees) {
  const std::string dir = MakeTempDir("cpfloc-castle-integer");
  BuildOptions build;
  build.sparse_dir = castle_dir_ + "/map";
  build.database_path = castle_dir_ + "/map/database.db";
  build.out_path = dir + "/castle_integer.cpfm";
  build.integer_centroids = true;
  ASSERT_TRUE(BuildModel(build).ok());
  auto model = Model::Open(build.out_path);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  for (const ModelSectionInfo& section : (*model)->sections()) {
    if (section.tag == "VCOC" || section.tag == "VWRD") EXPECT_EQ(section.element_type, "u8");
  }
  EXPECT_LT((*model)->file_size(), castle_->model->file_size());
  auto localizer = Localizer::Create(*model, {});
  ASSERT_TRUE(localizer.ok()) << localizer.status().ToString();
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    LocalizerOptions options = WithFocalMode(mode);
    const auto results = LocalizeAll(**localizer, queries_, options);
    const auto errors = EvaluateAndPrint(
        mode == FocalMode::kKnown ? "castle-P30, integer centroids, known focal"
                                  : "castle-P30, integer centroids, unknown focal",
        queries_, results, references_);
    ExpectAllWithinBounds(queries_, results, errors);
    for (const uint32_t search : {0u, 1u, 2u}) {
      options.quantizer_search = search;
      const auto other = LocalizeAll(**localizer, queries_, options);
      ASSERT_EQ(other.size(), results.size());
      for (size_t i = 0; i < results.size(); ++i) {
        EXPECT_EQ(other[i].success, results[i].success) << "search " << search;
        EXPECT_EQ(other[i].inlier_point_ids, results[i].inlier_point_ids) << "search " << search;
        EXPECT_EQ(other[i].cam_from_world_translation, results[i].cam_from_world_translation)
            << "search " << search;
      }
    }
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cpfloc::testing
