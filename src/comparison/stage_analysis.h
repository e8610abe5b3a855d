// Where a CPF variant loses the correct matches of a query: the cascade (METHOD.md steps 1-8) is
// re-run with the variant's options and every stage's matches are split into correct and wrong
// by the reference pose: a match is correct when its 3D point, projected with the reference
// pose and the query's intrinsics, lands within `correct_threshold_px` of its keypoint. The
// counts are those of the localizer's own run (same options, same deterministic code), so the
// diagnostics of the LocalizationResult give the same totals.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "filtering/filter_cascade.h"
#include "index/hamming_embedding.h"
#include "index/quantizer.h"
#include "model/model.h"
#include "pipeline/localization_result.h"
#include "pipeline/localizer_options.h"
#include "pipeline/query.h"
#include "util/status.h"

namespace cpfloc {

struct StageCounts {
  size_t total = 0;
  size_t correct = 0;
};

struct StageAnalysis {
  StageCounts matches;                // step 2: h <= tau
  StageCounts pool;                   // step 4: M (E > 0, i.e. past the ratio test)
  StageCounts feature_confident;      // step 4: FC
  StageCounts visibility_confident;   // step 6: VC, matches of the top-k images
  StageCounts visibility_pool;        // step 6: M^{d(k1)}
  StageCounts selection_candidates;   // step 7: VFC + VFC-I (all VC matches in baseline voting)
  StageCounts selection;              // step 8: the QSR selection (aux RANSAC input)
  StageCounts final_inliers;          // step 11: the result's inliers
  // Distinct query keypoints with at least one correct match at step 2: the most any later stage
  // could keep (a keypoint is one correspondence for the pose).
  size_t keypoints_with_correct_match = 0;
};

class StageAnalyzer {
 public:
  // The quantizer and embedder of a Localizer created with the same model and options.
  static StatusOr<std::unique_ptr<StageAnalyzer>> Create(std::shared_ptr<const Model> model,
                                                         const LocalizerOptions& options,
                                                         double correct_threshold_px = 4.0);

  // `result` is the localizer's result for this query (its inliers are classified too). Errors:
  // a query without intrinsics (the reference projection needs them), bad intrinsics, and the
  // cascade's own errors. Not thread-safe (one scratch per analyzer).
  StatusOr<StageAnalysis> Analyze(const QueryView& query,
                                  const Eigen::Quaterniond& reference_cam_from_world_rotation,
                                  const Eigen::Vector3d& reference_cam_from_world_translation,
                                  const LocalizationResult& result);

 private:
  StageAnalyzer(std::shared_ptr<const Model> model, const LocalizerOptions& options,
                double threshold, Quantizer quantizer, HammingEmbedder embedder)
      : model_(std::move(model)),
        options_(options),
        threshold_px_(threshold),
        quantizer_(std::move(quantizer)),
        embedder_(std::move(embedder)) {}

  std::shared_ptr<const Model> model_;
  LocalizerOptions options_;
  double threshold_px_;
  Quantizer quantizer_;
  HammingEmbedder embedder_;
  QuantizerScratch quantizer_scratch_;
  std::vector<uint32_t> words_;
  std::vector<uint64_t> signatures_;
  MatchingScratch matching_scratch_;
  std::vector<Match> all_matches_;
  CascadeScratch cascade_scratch_;
  CascadeResult cascade_result_;
};

// Per-stage medians over queries (of totals and of correct counts), for tables.
struct StageSummary {
  std::vector<std::string> stage_names;  // "matches", "pool", ...
  std::vector<double> median_total;
  std::vector<double> median_correct;
  double median_keypoints_with_correct_match = 0;
  // Queries with at least `min_inliers` keypoints holding a correct step-2 match: the most any
  // variant that works on step 2's matches (the cascade, a prior, a looser filter) could localize
  // (-1: not counted, e.g. a record written before this field).
  int num_queries_matchable = -1;
};
// `min_inliers`: the verdict's inlier count (PoseStageOptions::min_inliers) for
// num_queries_matchable.
StageSummary SummarizeStages(const std::vector<StageAnalysis>& analyses, size_t min_inliers);

}  // namespace cpfloc
