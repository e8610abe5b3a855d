// The `paper` preset (LocalizerOptions::PaperPreset: the paper as published, no refinement, fixed
// RANSAC iterations, most-inlier hypotheses) end to end on every shared real set, in both focal
// modes: every query localized (>= 12 final inliers), the share within (0.25 m, 2 deg) and the
// median position error against bars of its own, measured (docs/BENCHMARKS.md, "Deviations from
// the paper, measured"; the default's bars are in localizer_castle_test.cc).
//
// With a known focal the preset reaches the default's bar, every query within (0.25 m, 2 deg).
// With an unknown focal it does not on castle and castle-P19: without the final refinement the
// PFL focal's error becomes a depth error of (focal error) x (scene depth) (castle 0002.jpg: PFL
// f +1.4 % at 43 m, 0.5 m; paper_focal_diagnosis_test.cc shows the same matches with the list
// focal within the bar), so each keeps one query outside; those shares are the measured ones.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ostream>

#include "pipeline/castle_test_data.h"
#include "test_support/datasets.h"

namespace cpfloc::testing {
namespace {

struct PaperCase {
  const char* name;
  const char* map_dataset;    // the map's folder
  const char* query_dataset;  // the queries' folder (castle-P19 queries on the castle map)
  FocalMode focal;
  size_t num_queries;
  size_t min_within;          // queries within (0.25 m, 2 deg), measured
  double max_median_m;        // measured median x ~1.4, rounded up to the cm
  double max_focal_relative;  // unknown focal: |f - list f| / list f, worst measured x ~1.5
};

// Measured on 2026-12-17 (scripts/paper_deviations.sh, `paper preset` rows): within / median,
// on models of 50 descriptors per word, the automatic vocabulary density until session 15; the
// models here keep it. At the default 100 the preset with an unknown focal is lower on castle
// and castle-P19 (docs/BENCHMARKS.md "Vocabulary density": six k-means seeds, 65 vs 76 of 90).
// Unknown focal since issue 11's second step-9 pass on undistorted keypoints
// (pfl_undistort_selection): south_building 30/32, 7.9 cm -> 32/32, 4.7 cm; the others move
// within the PFL focal's own spread (castle 8.6 -> 11.0 cm, castle-P19 6.4 -> 6.3 cm, fountain
// 4.8 -> 5.0 cm); the known-focal rows are unchanged.
const PaperCase kCases[] = {
    // castle 6/6, 5.4 cm; unknown 5/6 (0002.jpg 0.5 m), 11.0 cm, focal <= 1.40 %.
    {"castle_known", kCastleDataset, kCastleDataset, FocalMode::kKnown, 6, 6, 0.08, 0},
    {"castle_unknown", kCastleDataset, kCastleDataset, FocalMode::kUnknown, 6, 5, 0.12, 0.022},
    // castle-P19 on the castle map: 9/9, 5.8 cm; unknown 8/9, 6.3 cm, focal <= 0.61 %.
    {"castle_p19_known", kCastleDataset, kCastleP19Dataset, FocalMode::kKnown, 9, 9, 0.08, 0},
    {"castle_p19_unknown", kCastleDataset, kCastleP19Dataset, FocalMode::kUnknown, 9, 8, 0.09, 0.01},
    // fountain 2/2, 1.8 cm; unknown 2/2, 5.0 cm, focal <= 0.76 %.
    {"fountain_known", kFountainDataset, kFountainDataset, FocalMode::kKnown, 2, 2, 0.03, 0},
    {"fountain_unknown", kFountainDataset, kFountainDataset, FocalMode::kUnknown, 2, 2, 0.07, 0.012},
    // south_building 32/32, 2.3 cm; unknown 32/32, 4.7 cm, focal <= 1.74 %.
    {"south_building_known", kSouthBuildingDataset, kSouthBuildingDataset, FocalMode::kKnown, 32, 32, 0.04, 0},
    {"south_building_unknown", kSouthBuildingDataset, kSouthBuildingDataset, FocalMode::kUnknown, 32, 32, 0.07, 0.026},
};

// The vocabulary density the bars above were measured with.
constexpr uint32_t kBarsDescriptorsPerWord = 50;

void PrintTo(const PaperCase& c, std::ostream* os) { *os << c.name; }

class PaperPresetTest : public ::testing::TestWithParam<PaperCase> {};

TEST_P(PaperPresetTest, LocalizesEveryQueryWithinItsMeasuredShareAndMedian) {
  const PaperCase& c = GetParam();
  CPFLOC_REQUIRE_DATASET(map_dir, c.map_dataset);
  CPFLOC_REQUIRE_DATASET(query_dir, c.query_dataset);
  const std::string map_name = std::string(c.map_dataset == kCastleDataset ? "castle" : c.map_dataset) + "_d50";
  const MapModel* map = GetMapModel(map_name, {map_dir}, {.descriptors_per_word = kBarsDescriptorsPerWord});
  ASSERT_NE(map, nullptr);
  LocalizerOptions options = LocalizerOptions::PaperPreset();
  options.focal_mode = c.focal;
  auto localizer = Localizer::Create(map->model, options);
  ASSERT_TRUE(localizer.ok()) << localizer.status().ToString();
  const std::vector<NamedQuery> queries = LoadQuerySet(query_dir);
  ASSERT_EQ(queries.size(), c.num_queries);
  const auto references = LoadReferencePoses(query_dir);
  const auto results = LocalizeAll(**localizer, queries, options);
  const auto errors = EvaluateAndPrint(std::string("paper preset, ") + c.name, queries, results, references);
  ASSERT_EQ(results.size(), queries.size());
  size_t within = 0;
  std::vector<double> positions;
  double worst_focal = 0.0;
  for (size_t i = 0; i < queries.size(); ++i) {
    SCOPED_TRACE(queries[i].entry.name);
    EXPECT_TRUE(results[i].success) << results[i].failure_reason;
    EXPECT_GE(results[i].num_inliers, options.pose.min_inliers);
    // The preset: no refinement, the paper's fixed 1000 iterations in both stages.
    EXPECT_FALSE(results[i].pose.refined);
    EXPECT_EQ(results[i].pose.final_iterations, 1000u);
    EXPECT_EQ(results[i].pose.auxiliary_iterations, 1000u);
    within += errors[i].position_m <= 0.25 && errors[i].rotation_deg <= 2.0 ? 1 : 0;
    positions.push_back(errors[i].position_m);
    if (c.focal == FocalMode::kUnknown) {
      ASSERT_TRUE(queries[i].query.intrinsics.has_value());
      const double list_focal = queries[i].query.intrinsics->params.at(0);
      EXPECT_FALSE(results[i].pose.focal_known);
      EXPECT_NEAR(results[i].focal_length, list_focal, c.max_focal_relative * list_focal);
      worst_focal = std::max(worst_focal, std::abs(results[i].focal_length - list_focal) / list_focal);
    }
  }
  std::printf("  within (0.25 m, 2 deg): %zu / %zu (bar %zu); worst focal error %.2f %%\n", within,
              queries.size(), c.min_within, 100.0 * worst_focal);
  EXPECT_GE(within, c.min_within);
  EXPECT_LE(Median(positions), c.max_median_m);
}

std::string CaseName(const ::testing::TestParamInfo<PaperCase>& info) { return info.param.name; }

INSTANTIATE_TEST_SUITE_P(RealSets, PaperPresetTest, ::testing::ValuesIn(kCases), CaseName);

}  // namespace
}  // namespace cpfloc::testing
