#include "filtering/filter_cascade.h"

#include <algorithm>
#include <string>

#include "filtering/feature_scoring.h"
#include "filtering/gaussian_weight.h"
#include "matching/point_order.h"
#include "util/timer.h"

namespace cpfloc {

uint32_t EffectivePriorHammingSlack(const CascadeOptions& options, uint32_t slack) {
  if (options.baseline_voting) return 0;
  const uint32_t tau = options.effective_hamming_threshold();
  return std::min(slack, options.signature_bits - std::min(tau, options.signature_bits));
}

Status RunMatchingStages(const InvertedFileView& inverted_file, const CascadeQuery& query,
                         const CascadeOptions& options, CascadeScratch& scratch, CascadeResult& result) {
  result.selection.clear();
  result.visibility_pool.clear();
  ++scratch.pool_generation;  // a new pool: the gathered visibility lists are stale
  CascadeDiagnostics& d = result.diagnostics;
  std::vector<ImageVote> top_k_images = std::move(d.top_k_images);  // keep its capacity
  d = CascadeDiagnostics();
  top_k_images.clear();
  d.top_k_images = std::move(top_k_images);
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  if (options.signature_bits != 64 * inverted_file.words_per_signature) {
    return InvalidArgumentError(
        "cascade options: signature_bits = " + std::to_string(options.signature_bits) +
        " but the model's signatures have " +
        std::to_string(64 * inverted_file.words_per_signature) + " bits");
  }
  d.num_query_descriptors = query.words.size();

  Timer timer;
  // With a pose prior, matching reaches tau + slack and KeepPriorRegionMatches keeps what the
  // region's budget allows (baseline voting keeps its own tau).
  const uint32_t tau = options.effective_hamming_threshold();
  const uint32_t slack = EffectivePriorHammingSlack(options, query.prior_hamming_slack);
  const bool region_bits = !query.allowed_images.empty() && !query.prior_region_points.empty() &&
                           !options.baseline_voting;
  const bool prior_region = region_bits && slack > 0;
  const bool region_only = region_bits && query.prior_region_only;
  MatchingOptions matching;
  matching.group_by_word = options.grouped_matching;
  matching.allow_simd = options.matching_simd;
  matching.num_threads = options.matching_threads;
  if (prior_region || region_only) {  // beyond tau (or everywhere), only the region's hits
    matching.region_points = query.prior_region_points;
    matching.region_threshold = tau;
    matching.region_at_every_distance = region_only;
  }
  CPFLOC_RETURN_IF_ERROR(MatchAgainstInvertedFile(inverted_file, query.words, query.signatures,
                                                  prior_region ? tau + slack : tau,
                                                  scratch.matching, result.matches, matching));
  uint32_t used_tau = tau;
  if (prior_region) {
    used_tau = KeepPriorRegionMatches(
        query.prior_region_points, tau, slack, scratch.prior_region, result.matches,
        region_only ? std::optional<size_t>(scratch.matching.num_within_region_threshold) : std::nullopt);
  }
  d.prior_hamming_threshold = used_tau;
  d.num_matches = result.matches.size();
  d.matching_ms = timer.ElapsedMs();

  timer.Restart();
  // w(h) up to the threshold used (above tau only for the prior's region).
  const GaussianWeight weight(options.gaussian_sigma, used_tau);
  FeatureScoringCounts scoring;
  scratch.pool_point_order.clear();
  if (options.baseline_voting) {
    d.num_ratio_test_passed = result.matches.size();
    d.ratio_test_ms = 0;
    scoring = ScoreMatchesBaselineAndKeepPool(weight, options.confidence_threshold, result.matches);
  } else {
    d.num_ratio_test_passed = ApplyBilateralHammingRatioTest(
        result.matches, options.image_ratio_threshold,
        options.ratio_test_offset ? RatioTestForm::kOffsetAllDistances
                                  : RatioTestForm::kPaperWithAuthorsGuards,
        scratch.ratio_test);
    d.ratio_test_ms = timer.ElapsedMs();
    timer.Restart();
    scoring = ScoreMatchesAndKeepPool(weight, options.confidence_threshold, result.matches,
                                      options.gather_visibility ? &scratch.pool_kept_from : nullptr);
    if (options.gather_visibility) {
      KeepSortedKeys(scratch.ratio_test.point_order, scratch.pool_kept_from,
                     &scratch.pool_old_to_new, &scratch.pool_point_order);
    }
  }
  d.num_pool = scoring.num_pool;
  d.num_feature_confident = scoring.num_feature_confident;
  d.effective_confidence_threshold = options.confidence_threshold;
  d.scoring_ms = timer.ElapsedMs();
  return Status::Ok();
}

Status RunSelectionStages(const VisibilityView& visibility, const CascadeQuery& query,
                          const CascadeOptions& options, double alpha, CascadeScratch& scratch,
                          CascadeResult& result) {
  result.selection.clear();
  result.visibility_pool.clear();
  CascadeDiagnostics& d = result.diagnostics;
  for (Match& m : result.matches) m.updated_score = m.score;  // step 7 of an earlier run
  d.effective_confidence_threshold = alpha;
  if (alpha != options.confidence_threshold) {
    d.num_feature_confident = 0;
    for (const Match& m : result.matches) d.num_feature_confident += IsFeatureConfident(m, alpha) ? 1 : 0;
  }

  Timer timer;
  // Counted in voting's time: the first reader of the lists.
  const MatchVisibility* gathered = nullptr;
  if (options.gather_visibility) {
    if (scratch.match_visibility_generation != scratch.pool_generation ||
        scratch.match_visibility_of != &visibility ||
        scratch.match_visibility.num_matches() != result.matches.size()) {
      scratch.match_visibility.Gather(result.matches, visibility, scratch.pool_point_order);
      scratch.match_visibility_generation = scratch.pool_generation;
      scratch.match_visibility_of = &visibility;
    }
    gathered = &scratch.match_visibility;
  }
  const VotingCounts voting =
      VoteForImages(result.matches, visibility, alpha, options.min_votes,
                    scratch.voting, scratch.ranked_images, query.allowed_images,
                    options.visibility_prefetch, gathered);
  d.num_images_voted = voting.num_images_voted;
  d.num_images_ranked = voting.num_images_ranked;
  d.voting_ms = timer.ElapsedMs();

  timer.Restart();
  VisibilitySelection& vis = scratch.visibility_selection;
  SelectVisibilityMatches(result.matches, visibility, scratch.ranked_images, options.top_k,
                          options.top_k1, options.image_distance_threshold, scratch.visibility,
                          vis, options.visibility_prefetch, gathered);
  d.top_k_images = vis.top_k_images;
  d.num_top_k_skipped = vis.num_top_k_skipped;
  d.num_visibility_confident = vis.confident.size();
  d.num_visibility_pool = vis.pool.size();
  result.visibility_pool = vis.pool;
  d.visibility_ms = timer.ElapsedMs();

  timer.Restart();
  TwoStepSelection& two_step = scratch.two_step_selection;
  if (options.baseline_voting) {
    SelectAllVisibilityConfident(vis.confident, two_step);
  } else {
    SelectTwoStep(result.matches, visibility, vis.top_k_images, vis.confident,
                  alpha, scratch.two_step, two_step, gathered);
  }
  d.num_vfc = two_step.vfc.size();
  d.num_vnfc = two_step.vnfc.size();
  d.num_vfc_inferred = two_step.vfc_inferred.size();
  d.two_step_ms = timer.ElapsedMs();

  timer.Restart();
  QsrSelection& qsr = scratch.qsr_selection;
  if (options.spatial_reconfiguration) {
    CPFLOC_RETURN_IF_ERROR(SelectWithSpatialReconfiguration(
        result.matches, two_step.vfc, two_step.vfc_inferred, query.keypoints_xy, query.image_width,
        query.image_height, options, scratch.qsr, qsr));
  } else {
    CPFLOC_RETURN_IF_ERROR(SelectWithoutSpatialReconfiguration(
        result.matches, two_step.vfc, two_step.vfc_inferred, query.keypoints_xy, query.image_width,
        query.image_height, options, scratch.qsr, qsr));
  }
  result.selection = qsr.selected;
  d.num_selected = qsr.selected.size();
  d.num_selected_vfc = qsr.num_vfc;
  d.num_selected_vfc_inferred = qsr.num_vfc_inferred;
  d.selected_per_bin = qsr.bin_selected;
  d.qsr_ms = timer.ElapsedMs();
  return Status::Ok();
}

Status RunFilterCascade(const InvertedFileView& inverted_file, const VisibilityView& visibility,
                        const CascadeQuery& query, const CascadeOptions& options,
                        CascadeScratch& scratch, CascadeResult& result) {
  CPFLOC_RETURN_IF_ERROR(RunMatchingStages(inverted_file, query, options, scratch, result));
  // Beyond the paper: alpha comes down to the min_feature_confident-th best score when fewer
  // matches reach it (cascade_options.h); steps 5-7 all use this one threshold.
  const double alpha = AdaptConfidenceThreshold(result.matches, options.confidence_threshold,
                                                options.min_feature_confident, scratch.scores);
  return RunSelectionStages(visibility, query, options, alpha, scratch, result);
}

}  // namespace cpfloc
