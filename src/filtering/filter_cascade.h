// METHOD.md online steps 2-8 in order, for one query: matching, bilateral ratio test, Gaussian
// scoring, voting, top-k / top-k1, two-step selection, QSR. Its outputs feed the geometry stage:
// `selection` for the auxiliary pose (step 9) and `visibility_pool` for the geometry-wise filter
// (step 10). Thread-safe with one shared read-only model and one CascadeScratch per thread.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "filtering/cascade_diagnostics.h"
#include "filtering/cascade_options.h"
#include "filtering/image_voting.h"
#include "filtering/match_visibility.h"
#include "filtering/prior_region_matching.h"
#include "filtering/spatial_reconfiguration.h"
#include "filtering/two_step_selection.h"
#include "filtering/visibility_selection.h"
#include "matching/hamming_ratio_test.h"
#include "matching/inverted_file_matcher.h"
#include "matching/match.h"
#include "model/views.h"
#include "util/status.h"

namespace cpfloc {

struct CascadeQuery {
  std::span<const uint32_t> words;       // visual word per query descriptor (step 1)
  std::span<const uint64_t> signatures;  // B/64 uint64 per descriptor (step 1)
  std::span<const float> keypoints_xy;   // x, y per descriptor, pixels, origin top-left corner
  uint32_t image_width = 0;
  uint32_t image_height = 0;
  // Beyond the paper (a pose prior): one flag per map image; when non-empty only flagged images
  // are voted for (VoteForImages), hence considered by the visibility stages.
  std::span<const uint8_t> allowed_images;
  // Beyond the paper (issue 15), with allowed_images: step 2's tau may grow by up to
  // prior_hamming_slack bits (never beyond B) for the points an allowed image sees (one bit per
  // point, MarkRegionPoints), while the region's matches stay within the whole map's count at
  // tau (filtering/prior_region_matching.h); empty or 0 keeps tau everywhere.
  std::span<const uint64_t> prior_region_points;
  uint32_t prior_hamming_slack = 0;
  // With prior_region_points: step 2 keeps only the region's points at every distance (the
  // prior's region matching: the ratio test then weighs a descriptor's candidates within the
  // region); false keeps the whole map's matches up to tau.
  bool prior_region_only = false;
};

struct CascadeScratch {
  MatchingScratch matching;
  PriorRegionMatchingScratch prior_region;
  RatioTestScratch ratio_test;
  VotingScratch voting;
  VisibilityScratch visibility;
  TwoStepScratch two_step;
  QsrScratch qsr;
  std::vector<ImageVote> ranked_images;
  VisibilitySelection visibility_selection;
  TwoStepSelection two_step_selection;
  QsrSelection qsr_selection;
  std::vector<double> scores;  // AdaptConfidenceThreshold
  // The pool's visibility lists (CascadeOptions::gather_visibility), gathered by the first
  // RunSelectionStages on a pool and reused by a second one (the lowered-alpha retry).
  MatchVisibility match_visibility;
  uint64_t pool_generation = 0;              // RunMatchingStages calls on this scratch
  uint64_t match_visibility_generation = 0;  // the pool generation match_visibility is of
  const VisibilityView* match_visibility_of = nullptr;
  // The pool's (point, match) keys sorted by point, kept from the ratio test's sort through the
  // pool's compaction (empty under baseline voting, which has no ratio test: Gather sorts).
  std::vector<uint64_t> pool_point_order;
  std::vector<uint32_t> pool_kept_from;   // scratch: old index of each pool match
  std::vector<uint32_t> pool_old_to_new;  // scratch
};

struct CascadeResult {
  std::vector<Match> matches;             // the pool M (E > 0), with all scores
  std::vector<uint32_t> selection;        // QSR selection: indices into matches (step 8)
  std::vector<uint32_t> visibility_pool;  // M^{d(k1)}: indices into matches (step 6)
  CascadeDiagnostics diagnostics;
};

// The prior's step-2 slack that RunMatchingStages applies: `slack` capped at B - tau, none under
// baseline voting (which keeps its own tau).
uint32_t EffectivePriorHammingSlack(const CascadeOptions& options, uint32_t slack);

// Steps 2-4: matching, the ratio test and the scores; afterwards result.matches is the pool M and
// the diagnostics of steps 2-4 are set (|FC| at options.confidence_threshold). Errors: invalid
// options (Validate), signature_bits not matching the inverted file, MatchAgainstInvertedFile's.
Status RunMatchingStages(const InvertedFileView& inverted_file, const CascadeQuery& query,
                         const CascadeOptions& options, CascadeScratch& scratch, CascadeResult& result);

// Steps 5-8 on the pool of RunMatchingStages with feature-confidence threshold `alpha` (voting,
// visibility, two-step selection, QSR); may run again on the same pool with another alpha
// (every score it changes is reset first). Errors: SelectWithSpatialReconfiguration's.
Status RunSelectionStages(const VisibilityView& visibility, const CascadeQuery& query,
                          const CascadeOptions& options, double alpha, CascadeScratch& scratch,
                          CascadeResult& result);

// Steps 2-8: RunMatchingStages, then RunSelectionStages at AdaptConfidenceThreshold's alpha
// (options.min_feature_confident). Errors: those of both.
Status RunFilterCascade(const InvertedFileView& inverted_file, const VisibilityView& visibility,
                        const CascadeQuery& query, const CascadeOptions& options,
                        CascadeScratch& scratch, CascadeResult& result);

}  // namespace cpfloc
