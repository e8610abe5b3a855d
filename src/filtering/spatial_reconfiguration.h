// METHOD.md step 8 / paper Eq. 10: quality-aware spatial reconfiguration (QSR) of the VFC and
// VFC-I matches into the at most N matches given to the auxiliary pose.
//
// Deterministic reading of the paper:
// - Bins: the image is cut into bins_x x bins_y equal cells; keypoint (x, y) is in pixels with
//   (0, 0) at the top-left corner of the top-left pixel; column = floor(x * bins_x / width),
//   clamped to [0, bins_x - 1] (likewise rows); a non-finite coordinate goes to column / row 0.
//   Bin index = row * bins_x + column.
// - N_b = number of VFC + VFC-I matches in bin b; R_b = sqrt(N_b) / sum_i sqrt(N_i).
// - Quotas R_b N are rounded by largest remainders: every bin gets floor(R_b N), and the slots
//   left (N minus their sum) go one each to the bins with the largest fractional parts, ties to
//   the lower bin index. So quotas sum to exactly N and an empty bin gets 0. A quota above N_b
//   simply cannot be filled (the paper does not redistribute it).
// - First pass: each bin takes its best VFC matches up to its quota (highest E, then lower query
//   index, then lower point id).
// - Second pass: at most floor(beta N_VFC) VFC-I matches overall, N_VFC = VFC matches taken in
//   the first pass. The VFC-I matches of bins still under quota are taken in one global order
//   (highest E', then lower query index, then lower point id), each only if its bin is still
//   under quota, until that budget is used.
// - Output order: the VFC taken, best first, then the VFC-I taken, best first.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "filtering/cascade_options.h"
#include "matching/match.h"
#include "util/status.h"

namespace cpfloc {

struct QsrSelection {
  std::vector<uint32_t> selected;     // indices into the pool
  uint32_t num_vfc = 0;               // N_VFC: VFC matches in `selected`
  uint32_t num_vfc_inferred = 0;      // VFC-I matches in `selected`
  std::vector<uint32_t> bin_matches;  // N_b, row-major bins
  std::vector<uint32_t> bin_quotas;   // rounded R_b N
  std::vector<uint32_t> bin_selected; // matches taken per bin
};

struct QsrScratch {
  struct Candidate {
    uint32_t index;  // into the pool
    uint32_t bin;
    // The sort's keys, copied from the match before sorting (the comparator then reads no
    // 48-byte match at random).
    double key = 0.0;
    uint32_t query_index = 0;
    uint32_t point_id = 0;
  };
  std::vector<Candidate> vfc;
  std::vector<Candidate> vfc_inferred;
  std::vector<double> remainders;
  std::vector<uint32_t> bin_order;
  QsrSelection reference;  // the QSR selection the "without QSR" ablation matches in size
};

// `vfc` and `vfc_inferred` are disjoint index lists into `pool` (TwoStepSelection).
// keypoints_xy holds x, y per query descriptor. Uses options.qsr_budget, qsr_bins_x, qsr_bins_y,
// inferred_ratio. InvalidArgument if the image size is 0 or a match's query index has no
// keypoint.
Status SelectWithSpatialReconfiguration(std::span<const Match> pool,
                                        std::span<const uint32_t> vfc,
                                        std::span<const uint32_t> vfc_inferred,
                                        std::span<const float> keypoints_xy, uint32_t image_width,
                                        uint32_t image_height, const CascadeOptions& options,
                                        QsrScratch& scratch, QsrSelection& selection);

// Ablation "without QSR": runs QSR only for its counts N_VFC and N_VFC-I, then takes the N_VFC
// best VFC by E and the N_VFC-I best VFC-I by E' regardless of bins. Bin statistics are those of
// the QSR run.
Status SelectWithoutSpatialReconfiguration(std::span<const Match> pool,
                                           std::span<const uint32_t> vfc,
                                           std::span<const uint32_t> vfc_inferred,
                                           std::span<const float> keypoints_xy,
                                           uint32_t image_width, uint32_t image_height,
                                           const CascadeOptions& options, QsrScratch& scratch,
                                           QsrSelection& selection);

// Quotas by largest remainders, exposed for tests: quotas[b] for counts[b], summing to `budget`
// when any count is positive, else all 0.
void ComputeQsrQuotas(std::span<const uint32_t> bin_matches, uint32_t budget,
                      std::vector<double>& remainders, std::vector<uint32_t>& bin_order,
                      std::vector<uint32_t>& quotas);

}  // namespace cpfloc
