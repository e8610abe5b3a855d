#include "comparison/stage_analysis.h"

#include <algorithm>
#include <unordered_set>

#include "eval/evaluation.h"
#include "filtering/feature_scoring.h"
#include "geometry/camera_model.h"

namespace cpfloc {

StatusOr<std::unique_ptr<StageAnalyzer>> StageAnalyzer::Create(std::shared_ptr<const Model> model,
                                                              const LocalizerOptions& options,
                                                              double correct_threshold_px) {
  if (model == nullptr) return InvalidArgumentError("stage analysis needs a model");
  if (!(correct_threshold_px > 0)) {
    return InvalidArgumentError("stage analysis: correct_threshold_px is " +
                                std::to_string(correct_threshold_px) + "; must be > 0");
  }
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  QuantizerOptions quantizer_options;
  quantizer_options.coarse_probes = options.coarse_probes;
  CPFLOC_ASSIGN_OR_RETURN(Quantizer quantizer, Quantizer::Create(model->vocabulary(), quantizer_options));
  CPFLOC_ASSIGN_OR_RETURN(HammingEmbedder embedder, HammingEmbedder::Create(model->hamming_embedding()));
  return std::unique_ptr<StageAnalyzer>(new StageAnalyzer(
      std::move(model), options, correct_threshold_px, std::move(quantizer), std::move(embedder)));
}

StatusOr<StageAnalysis> StageAnalyzer::Analyze(const QueryView& query,
                                               const Eigen::Quaterniond& reference_rotation,
                                               const Eigen::Vector3d& reference_translation,
                                               const LocalizationResult& result) {
  if (query.intrinsics == nullptr) {
    return InvalidArgumentError("stage analysis: the query has no intrinsics to project with");
  }
  CPFLOC_ASSIGN_OR_RETURN(const CameraModel camera,
                          CameraModel::Create(query.intrinsics->colmap_model_id,
                                              static_cast<int>(query.image_width),
                                              static_cast<int>(query.image_height),
                                              query.intrinsics->params));
  const PointsView& points = model_->points();
  const Eigen::Matrix3d rotation = reference_rotation.normalized().toRotationMatrix();
  const Eigen::Vector3d origin(points.origin[0], points.origin[1], points.origin[2]);
  const double threshold_squared = threshold_px_ * threshold_px_;
  auto is_correct = [&](uint32_t query_index, uint32_t point_id) {
    const float* offset = points.offsets_xyz.data() + 3ull * point_id;
    const Eigen::Vector3d world = origin + Eigen::Vector3d(offset[0], offset[1], offset[2]);
    const Eigen::Vector3d in_camera = rotation * world + reference_translation;
    if (in_camera.z() <= 1e-9) return false;
    const Eigen::Vector2d pixel = camera.NormalizedToImage(in_camera.head<2>() / in_camera.z());
    const Eigen::Vector2d keypoint(query.keypoints_xy[2 * query_index],
                                   query.keypoints_xy[2 * query_index + 1]);
    return (pixel - keypoint).squaredNorm() < threshold_squared;
  };

  // Step 1, as the localizer does it.
  const size_t n = query.num_features();
  words_.resize(n);
  signatures_.resize(n * embedder_.words_per_signature());
  CPFLOC_RETURN_IF_ERROR(quantizer_.AssignBatch(query.descriptors, n, words_, &quantizer_scratch_));
  CPFLOC_RETURN_IF_ERROR(embedder_.ComputeSignatures(words_, query.descriptors, n, signatures_));

  StageAnalysis analysis;
  // Step 2 alone (the cascade keeps only the pool).
  const CascadeOptions& cascade = options_.cascade;
  CPFLOC_RETURN_IF_ERROR(MatchAgainstInvertedFile(model_->inverted_file(), words_, signatures_,
                                                  cascade.effective_hamming_threshold(), matching_scratch_,
                                                  all_matches_));
  std::unordered_set<uint32_t> keypoints_with_correct_match;
  for (const Match& m : all_matches_) {
    ++analysis.matches.total;
    if (is_correct(m.query_index, m.point_id)) {
      ++analysis.matches.correct;
      keypoints_with_correct_match.insert(m.query_index);
    }
  }
  analysis.keypoints_with_correct_match = keypoints_with_correct_match.size();

  // Steps 2-8, steps 5-8 at the alpha the localizer's answer came from (the paper's, or the
  // lowered one of CascadeOptions::min_feature_confident, first or after a failure).
  CascadeQuery cascade_query;
  cascade_query.words = words_;
  cascade_query.signatures = signatures_;
  cascade_query.keypoints_xy = query.keypoints_xy;
  cascade_query.image_width = query.image_width;
  cascade_query.image_height = query.image_height;
  CPFLOC_RETURN_IF_ERROR(RunMatchingStages(model_->inverted_file(), cascade_query, cascade,
                                           cascade_scratch_, cascade_result_));
  const double alpha = result.cascade.effective_confidence_threshold > 0
                           ? result.cascade.effective_confidence_threshold
                           : cascade.confidence_threshold;
  CPFLOC_RETURN_IF_ERROR(RunSelectionStages(model_->visibility(), cascade_query, cascade, alpha,
                                            cascade_scratch_, cascade_result_));
  const std::vector<Match>& pool = cascade_result_.matches;
  auto count = [&](const std::vector<uint32_t>& indices, StageCounts* counts) {
    for (uint32_t i : indices) {
      ++counts->total;
      counts->correct += is_correct(pool[i].query_index, pool[i].point_id);
    }
  };
  for (const Match& m : pool) {
    const bool correct = is_correct(m.query_index, m.point_id);
    ++analysis.pool.total;
    analysis.pool.correct += correct;
    if (IsFeatureConfident(m, cascade_result_.diagnostics.effective_confidence_threshold)) {
      ++analysis.feature_confident.total;
      analysis.feature_confident.correct += correct;
    }
  }
  count(cascade_scratch_.visibility_selection.confident, &analysis.visibility_confident);
  count(cascade_result_.visibility_pool, &analysis.visibility_pool);
  count(cascade_scratch_.two_step_selection.vfc, &analysis.selection_candidates);
  count(cascade_scratch_.two_step_selection.vfc_inferred, &analysis.selection_candidates);
  count(cascade_result_.selection, &analysis.selection);
  for (size_t i = 0; i < result.inlier_query_indices.size() && i < result.inlier_point_ids.size(); ++i) {
    ++analysis.final_inliers.total;
    analysis.final_inliers.correct += is_correct(result.inlier_query_indices[i], result.inlier_point_ids[i]);
  }
  return analysis;
}

StageSummary SummarizeStages(const std::vector<StageAnalysis>& analyses, size_t min_inliers) {
  StageSummary summary;
  using Member = StageCounts StageAnalysis::*;
  const std::pair<const char*, Member> stages[] = {
      {"matches", &StageAnalysis::matches},
      {"pool", &StageAnalysis::pool},
      {"feature_confident", &StageAnalysis::feature_confident},
      {"visibility_confident", &StageAnalysis::visibility_confident},
      {"visibility_pool", &StageAnalysis::visibility_pool},
      {"selection_candidates", &StageAnalysis::selection_candidates},
      {"selection", &StageAnalysis::selection},
      {"final_inliers", &StageAnalysis::final_inliers},
  };
  auto median = [](std::vector<double> values) {
    std::sort(values.begin(), values.end());
    return eval::Quantile(values, 0.5);
  };
  for (const auto& [name, member] : stages) {
    std::vector<double> totals, corrects;
    for (const StageAnalysis& a : analyses) {
      totals.push_back(static_cast<double>((a.*member).total));
      corrects.push_back(static_cast<double>((a.*member).correct));
    }
    summary.stage_names.push_back(name);
    summary.median_total.push_back(median(totals));
    summary.median_correct.push_back(median(corrects));
  }
  std::vector<double> possible;
  for (const StageAnalysis& a : analyses) possible.push_back(static_cast<double>(a.keypoints_with_correct_match));
  summary.median_keypoints_with_correct_match = median(possible);
  summary.num_queries_matchable = static_cast<int>(
      std::count_if(analyses.begin(), analyses.end(),
                    [&](const StageAnalysis& a) { return a.keypoints_with_correct_match >= min_inliers; }));
  return summary;
}

}  // namespace cpfloc
