#include "pipeline/option_overrides.h"

#include <charconv>
#include <cstdlib>
#include <functional>
#include <map>

namespace cpfloc {
namespace {

struct Entry {
  std::string description;
  std::function<Status(std::string_view, LocalizerOptions*)> apply;
};

template <typename T>
Status Parse(std::string_view name, std::string_view text, T* out) {
  if constexpr (std::is_same_v<T, bool>) {
    if (text == "true" || text == "1") { *out = true; return Status::Ok(); }
    if (text == "false" || text == "0") { *out = false; return Status::Ok(); }
  } else if constexpr (std::is_floating_point_v<T>) {
    const std::string s(text);
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (!s.empty() && end == s.c_str() + s.size()) { *out = static_cast<T>(v); return Status::Ok(); }
  } else {
    T v{};
    const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
    if (ec == std::errc() && ptr == text.data() + text.size()) { *out = v; return Status::Ok(); }
  }
  return InvalidArgumentError("option " + std::string(name) + ": cannot parse '" +
                              std::string(text) + "'");
}

#define CPFLOC_OPTION(map, key, member, text)                                            \
  map[key] = Entry{text, [](std::string_view v, LocalizerOptions* o) {                  \
                     return Parse(key, v, &o->member);                                  \
                   }}

const std::map<std::string, Entry, std::less<>>& Table() {
  static const auto* table = [] {
    auto* m = new std::map<std::string, Entry, std::less<>>();
    auto& t = *m;
    CPFLOC_OPTION(t, "hamming_threshold", cascade.hamming_threshold, "tau: match if h <= tau (step 2)");
    CPFLOC_OPTION(t, "image_ratio_threshold", cascade.image_ratio_threshold, "phi: image-side ratio test (step 3)");
    CPFLOC_OPTION(t, "gaussian_sigma", cascade.gaussian_sigma, "sigma of w(h) (step 4, default B/4)");
    CPFLOC_OPTION(t, "confidence_threshold", cascade.confidence_threshold, "alpha: FC / VFC threshold (steps 4, 7)");
    CPFLOC_OPTION(t, "min_votes", cascade.min_votes, "images with fewer votes dropped (step 5)");
    CPFLOC_OPTION(t, "prior_hamming_slack", prior.hamming_slack, "beyond the paper, with a pose prior: step 2's tau may grow by this many bits inside the prior's region, within the whole map's match count at tau (0 = off)");
    CPFLOC_OPTION(t, "prior_region_matching", prior.region_matching, "beyond the paper, with a pose prior: step 2 keeps only the points the prior's images see, so the ratio test and later stages work on the region's candidates (0 = the whole map's matches up to tau)");
    CPFLOC_OPTION(t, "prior_slack_on_failure_only", prior.slack_on_failure_only, "beyond the paper, with a pose prior: the restricted attempt runs at tau first and only a failed one again with prior_hamming_slack (0 = the slack from the first attempt)");
    CPFLOC_OPTION(t, "top_k", cascade.top_k, "k: images forming VC (step 6)");
    CPFLOC_OPTION(t, "top_k1", cascade.top_k1, "k1: images forming the pool (step 6)");
    CPFLOC_OPTION(t, "qsr_budget", cascade.qsr_budget, "N: QSR selection size (step 8)");
    CPFLOC_OPTION(t, "qsr_bins_x", cascade.qsr_bins_x, "QSR bins across the width (step 8)");
    CPFLOC_OPTION(t, "qsr_bins_y", cascade.qsr_bins_y, "QSR bins across the height (step 8)");
    CPFLOC_OPTION(t, "inferred_ratio", cascade.inferred_ratio, "beta: VFC-I share in QSR (step 8)");
    CPFLOC_OPTION(t, "ratio_test_offset", cascade.ratio_test_offset, "deviation: 1 = +1 on every ratio-test distance (ours), 0 = the paper's ratios with the authors' h = 0 guards (step 3)");
    CPFLOC_OPTION(t, "min_feature_confident", cascade.min_feature_confident, "beyond the paper: alpha comes down to the score of the N-th best match when fewer reach it; 0 = the paper's fixed alpha (steps 4-7)");
    CPFLOC_OPTION(t, "image_distance_threshold", cascade.image_distance_threshold, "authors' rule: skip a top-k image whose votes average h above this; 0 = off (steps 6-7)");
    CPFLOC_OPTION(t, "baseline_voting", cascade.baseline_voting, "ablation: baseline voting (with baseline_hamming_threshold)");
    CPFLOC_OPTION(t, "baseline_hamming_threshold", cascade.baseline_hamming_threshold, "tau of the baseline voting (paper's best: 11)");
    CPFLOC_OPTION(t, "spatial_reconfiguration", cascade.spatial_reconfiguration, "false: ablation without QSR");
    CPFLOC_OPTION(t, "grouped_matching", cascade.grouped_matching, "speed only: 1 = each inverted list scanned once for all descriptors of its word, 0 = once per descriptor (same matches)");
    CPFLOC_OPTION(t, "matching_simd", cascade.matching_simd, "speed only: 1 = AVX-512 VPOPCNTQ list scan where present, 0 = portable (same matches)");
    CPFLOC_OPTION(t, "gather_visibility", cascade.gather_visibility, "speed only: 1 = the pool's visibility lists gathered once per query in point order for voting, visibility and two-step, 0 = each reads the graph (same result)");
    CPFLOC_OPTION(t, "visibility_prefetch", cascade.visibility_prefetch, "speed only: 1 = prefetch visibility lists in voting / visibility selection, 0 = none (same result)");
    CPFLOC_OPTION(t, "auxiliary_ransac_iterations", pose.auxiliary_ransac_iterations, "aux RANSAC iterations (step 9)");
    CPFLOC_OPTION(t, "auxiliary_inlier_threshold_px", pose.auxiliary_inlier_threshold_px, "aux RANSAC threshold (step 9)");
    CPFLOC_OPTION(t, "pfl_num_hypotheses", pose.pfl_num_hypotheses, "PFL: top hypotheses (step 9)");
    CPFLOC_OPTION(t, "pfl_inlier_ratio", pose.pfl_inlier_ratio, "PFL: inlier ratio to the best (step 9)");
    CPFLOC_OPTION(t, "pfl_min_iterations", pose.pfl_min_iterations, "aux RANSAC minimum iterations with PFL");
    CPFLOC_OPTION(t, "principal_focal_length", pose.principal_focal_length, "false: ablation without PFL");
    CPFLOC_OPTION(t, "geometry_filter_threshold_px", pose.geometry_filter_threshold_px, "theta (step 10)");
    CPFLOC_OPTION(t, "geometry_filter_whole_pool", pose.geometry_filter_whole_pool, "deviation: 1 = step 10 filters the whole pool M (ours), 0 = only M^{d(k1)} (the paper)");
    CPFLOC_OPTION(t, "final_ransac_iterations", pose.final_ransac_iterations, "final RANSAC iterations (step 11)");
    CPFLOC_OPTION(t, "final_inlier_threshold_px", pose.final_inlier_threshold_px, "final inlier threshold (step 11)");
    CPFLOC_OPTION(t, "min_inliers", pose.min_inliers, "localized if inliers >= this (step 11)");
    CPFLOC_OPTION(t, "min_focal_factor", pose.min_focal_factor, "P4Pf focal range, x max(w, h)");
    CPFLOC_OPTION(t, "max_focal_factor", pose.max_focal_factor, "P4Pf focal range, x max(w, h)");
    CPFLOC_OPTION(t, "ransac_confidence", pose.ransac_confidence, "deviation: early stopping confidence (1 = the paper's fixed iterations)");
    CPFLOC_OPTION(t, "msac_scoring", pose.msac_scoring, "deviation: 1 = MSAC score (ours), 0 = most inliers (the paper)");
    CPFLOC_OPTION(t, "deduplicate_hypotheses", pose.deduplicate_hypotheses, "deviation: 1 = PFL keeps a hypothesis found again once (ours), 0 = every one (the paper)");
    CPFLOC_OPTION(t, "pfl_lower_median", pose.pfl_lower_median, "deviation: 1 = lower median of an even PFL count (authors), 0 = the middle one with more inliers (ours)");
    CPFLOC_OPTION(t, "pfl_one_hypothesis_per_sample", pose.pfl_one_hypothesis_per_sample, "deviation: 1 = only each RANSAC sample's best P4Pf solution is a PFL hypothesis (authors), 0 = every solution (ours)");
    CPFLOC_OPTION(t, "pfl_undistort_selection", pose.pfl_undistort_selection, "unknown focal with the request's distortion: 1 = step 9 again on its selection undistorted with the first f, 0 = one pass on distorted keypoints");
    CPFLOC_OPTION(t, "ransac_seed", pose.ransac_seed, "RANSAC seed");
    CPFLOC_OPTION(t, "local_optimization", pose.local_optimization, "LO-RANSAC (beyond the paper)");
    CPFLOC_OPTION(t, "refine_final_pose", pose.refine_final_pose, "deviation: final non-linear refinement (beyond the paper; 0 = the paper)");
    CPFLOC_OPTION(t, "refine_focal", pose.refine_focal, "refine the focal too when unknown");
    CPFLOC_OPTION(t, "refinement_rounds", pose.refinement_rounds, "refine / re-select rounds");
    CPFLOC_OPTION(t, "focal_prior_px", pose.focal_prior_px, "unknown focal: prior on f in the refinement (px; 0: none)");
    CPFLOC_OPTION(t, "focal_prior_relative_sigma", pose.focal_prior_relative_sigma, "relative 1-sigma of focal_prior_px (0.05 = 5 %)");
    CPFLOC_OPTION(t, "min_focal_px", pose.min_focal_px, "unknown focal: P4Pf focal range, px (0: min_focal_factor)");
    CPFLOC_OPTION(t, "max_focal_px", pose.max_focal_px, "unknown focal: P4Pf focal range, px (0: max_focal_factor)");
    CPFLOC_OPTION(t, "intra_query_threads", intra_query_threads, "speed only: threads for one query's quantization, embedding and matching (same result)");
    CPFLOC_OPTION(t, "lower_alpha_on_failure_only", lower_alpha_on_failure_only, "beyond the paper, with min_feature_confident: 1 = the lowered alpha only after the paper's alpha failed, 0 = from the start (steps 5-11)");
    CPFLOC_OPTION(t, "lowered_alpha_auxiliary_ransac_iterations", lowered_alpha_auxiliary_ransac_iterations, "beyond the paper: aux RANSAC iteration cap (step 9) in the lowered-alpha retry (0 = auxiliary_ransac_iterations)");
    CPFLOC_OPTION(t, "lowered_alpha_focal_grid_step", lowered_alpha_focal_grid_step, "beyond the paper: unknown focal, the lowered-alpha retry's step 9 also runs P3P over a focal grid with neighbours this factor apart (0 = P4Pf only)");
    CPFLOC_OPTION(t, "lowered_alpha_focal_grid_iterations", lowered_alpha_focal_grid_iterations, "beyond the paper: the focal grid's RANSAC sample cap in the lowered-alpha retry");
    CPFLOC_OPTION(t, "quantizer_search", quantizer_search, "speed only: step 1's re-ranking at 1/128 precision, 0 = query by query (before), 1 = the words' row selection in one AVX-512 call, 2 = second int8 pass over every panel, no bound, 3 = one int8 pass with exact integer scores on integer centroids (--integer-centroids), else 1 (same words)");
    CPFLOC_OPTION(t, "coarse_probes", coarse_probes, "deviation: coarse cells searched per query descriptor (step 1; 2 ours, 4 = the map's, the paper)");
    CPFLOC_OPTION(t, "prior_fallback_to_global", prior.fallback_to_global, "beyond the paper: a failed prior-restricted attempt is retried as the global search (issue 15)");
    CPFLOC_OPTION(t, "stream_radius_m", prior.stream_radius_m, "LocalizeStream: radius of the prior from the last localized frame, metres");
    CPFLOC_OPTION(t, "stream_radius_growth_m_per_s", prior.stream_radius_growth_m_per_s, "LocalizeStream: the radius grows this much per second since that frame");
    CPFLOC_OPTION(t, "stream_max_radius_m", prior.stream_max_radius_m, "LocalizeStream: largest stream prior radius, metres");
    return m;
  }();
  return *table;
}

#undef CPFLOC_OPTION

}  // namespace

Status ApplyOptionOverride(std::string_view name, std::string_view value, LocalizerOptions* options) {
  const auto& table = Table();
  const auto it = table.find(name);
  if (it == table.end()) {
    std::string known;
    for (const auto& [key, entry] : table) known += (known.empty() ? "" : ", ") + key;
    return InvalidArgumentError("unknown option '" + std::string(name) + "'; known: " + known);
  }
  return it->second.apply(value, options);
}

Status ApplyOptionOverride(std::string_view assignment, LocalizerOptions* options) {
  const size_t eq = assignment.find('=');
  if (eq == std::string_view::npos || eq == 0) {
    return InvalidArgumentError("option override '" + std::string(assignment) +
                                "' is not of the form name=value");
  }
  return ApplyOptionOverride(assignment.substr(0, eq), assignment.substr(eq + 1), options);
}

std::vector<std::pair<std::string, std::string>> OptionOverrideNames() {
  std::vector<std::pair<std::string, std::string>> names;
  for (const auto& [key, entry] : Table()) names.emplace_back(key, entry.description);
  return names;
}

}  // namespace cpfloc
