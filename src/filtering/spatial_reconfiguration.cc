#include "filtering/spatial_reconfiguration.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

namespace cpfloc {
namespace {

uint32_t CellOf(float coordinate, uint32_t extent, uint32_t cells) {
  const double scaled = static_cast<double>(coordinate) * cells / extent;
  if (!(scaled >= 0)) return 0;  // negative or NaN
  if (scaled >= cells) return cells - 1;
  return static_cast<uint32_t>(scaled);
}

// Best first: higher `key` score, then lower query index, then lower point id.
template <typename Key>
void SortBest(std::vector<QsrScratch::Candidate>& candidates, std::span<const Match> pool,
              Key key) {
  for (QsrScratch::Candidate& c : candidates) {
    const Match& m = pool[c.index];
    c.key = key(m);
    c.query_index = m.query_index;
    c.point_id = m.point_id;
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const QsrScratch::Candidate& a, const QsrScratch::Candidate& b) {
              if (a.key != b.key) return a.key > b.key;
              if (a.query_index != b.query_index) return a.query_index < b.query_index;
              return a.point_id < b.point_id;
            });
}

double ScoreOf(const Match& m) { return m.score; }
double UpdatedScoreOf(const Match& m) { return m.updated_score; }

Status BinCandidates(std::span<const Match> pool, std::span<const uint32_t> indices,
                     std::span<const float> keypoints_xy, uint32_t image_width,
                     uint32_t image_height, const CascadeOptions& options,
                     std::vector<QsrScratch::Candidate>& out) {
  out.clear();
  for (uint32_t index : indices) {
    if (index >= pool.size()) {
      return InvalidArgumentError("QSR: match index " + std::to_string(index) + " >= pool size " +
                                  std::to_string(pool.size()));
    }
    const uint32_t q = pool[index].query_index;
    if (2 * static_cast<size_t>(q) + 1 >= keypoints_xy.size()) {
      return InvalidArgumentError("QSR: query descriptor " + std::to_string(q) +
                                  " has no keypoint (keypoints_xy holds " +
                                  std::to_string(keypoints_xy.size() / 2) + ")");
    }
    const uint32_t column = CellOf(keypoints_xy[2 * q], image_width, options.qsr_bins_x);
    const uint32_t row = CellOf(keypoints_xy[2 * q + 1], image_height, options.qsr_bins_y);
    out.push_back({index, row * options.qsr_bins_x + column});
  }
  return Status::Ok();
}

}  // namespace

void ComputeQsrQuotas(std::span<const uint32_t> bin_matches, uint32_t budget,
                      std::vector<double>& remainders, std::vector<uint32_t>& bin_order,
                      std::vector<uint32_t>& quotas) {
  const size_t num_bins = bin_matches.size();
  quotas.assign(num_bins, 0);
  remainders.assign(num_bins, 0.0);
  double root_sum = 0.0;
  for (uint32_t n : bin_matches) root_sum += std::sqrt(static_cast<double>(n));
  if (root_sum <= 0) return;

  uint64_t assigned = 0;
  for (size_t b = 0; b < num_bins; ++b) {
    const double exact = budget * std::sqrt(static_cast<double>(bin_matches[b])) / root_sum;
    // The epsilon keeps an exact quota such as 25 from flooring to 24 through rounding.
    const double whole = std::floor(exact + 1e-9);
    quotas[b] = static_cast<uint32_t>(whole);
    remainders[b] = bin_matches[b] > 0 ? std::max(0.0, exact - whole) : -1.0;
    assigned += quotas[b];
  }
  if (assigned >= budget) return;
  bin_order.resize(num_bins);
  std::iota(bin_order.begin(), bin_order.end(), 0u);
  std::stable_sort(bin_order.begin(), bin_order.end(),
                   [&](uint32_t a, uint32_t b) { return remainders[a] > remainders[b]; });
  uint64_t left = budget - assigned;
  for (size_t i = 0; left > 0 && i < num_bins; ++i) {
    if (bin_matches[bin_order[i]] == 0) break;  // empty bins sort last and never get a slot
    quotas[bin_order[i]] += 1;
    --left;
  }
}

Status SelectWithSpatialReconfiguration(std::span<const Match> pool, std::span<const uint32_t> vfc,
                                        std::span<const uint32_t> vfc_inferred,
                                        std::span<const float> keypoints_xy, uint32_t image_width,
                                        uint32_t image_height, const CascadeOptions& options,
                                        QsrScratch& scratch, QsrSelection& selection) {
  selection.selected.clear();
  selection.num_vfc = 0;
  selection.num_vfc_inferred = 0;
  if (image_width == 0 || image_height == 0) {
    return InvalidArgumentError("QSR: image size " + std::to_string(image_width) + "x" +
                                std::to_string(image_height) + ", both must be >= 1");
  }
  if (options.qsr_bins_x == 0 || options.qsr_bins_y == 0) {
    return InvalidArgumentError("QSR: qsr_bins_x and qsr_bins_y must be >= 1");
  }
  CPFLOC_RETURN_IF_ERROR(
      BinCandidates(pool, vfc, keypoints_xy, image_width, image_height, options, scratch.vfc));
  CPFLOC_RETURN_IF_ERROR(BinCandidates(pool, vfc_inferred, keypoints_xy, image_width, image_height,
                                       options, scratch.vfc_inferred));

  const size_t num_bins = static_cast<size_t>(options.qsr_bins_x) * options.qsr_bins_y;
  selection.bin_matches.assign(num_bins, 0);
  selection.bin_selected.assign(num_bins, 0);
  for (const auto& c : scratch.vfc) selection.bin_matches[c.bin] += 1;
  for (const auto& c : scratch.vfc_inferred) selection.bin_matches[c.bin] += 1;
  ComputeQsrQuotas(selection.bin_matches, options.qsr_budget, scratch.remainders, scratch.bin_order,
                   selection.bin_quotas);

  SortBest(scratch.vfc, pool, ScoreOf);
  for (const auto& c : scratch.vfc) {
    if (selection.bin_selected[c.bin] >= selection.bin_quotas[c.bin]) continue;
    selection.bin_selected[c.bin] += 1;
    selection.selected.push_back(c.index);
  }
  selection.num_vfc = static_cast<uint32_t>(selection.selected.size());

  const uint64_t inferred_budget =
      static_cast<uint64_t>(std::floor(options.inferred_ratio * selection.num_vfc + 1e-9));
  if (inferred_budget == 0) return Status::Ok();
  SortBest(scratch.vfc_inferred, pool, UpdatedScoreOf);
  for (const auto& c : scratch.vfc_inferred) {
    if (selection.num_vfc_inferred >= inferred_budget) break;
    if (selection.bin_selected[c.bin] >= selection.bin_quotas[c.bin]) continue;
    selection.bin_selected[c.bin] += 1;
    selection.selected.push_back(c.index);
    selection.num_vfc_inferred += 1;
  }
  return Status::Ok();
}

Status SelectWithoutSpatialReconfiguration(std::span<const Match> pool,
                                           std::span<const uint32_t> vfc,
                                           std::span<const uint32_t> vfc_inferred,
                                           std::span<const float> keypoints_xy,
                                           uint32_t image_width, uint32_t image_height,
                                           const CascadeOptions& options, QsrScratch& scratch,
                                           QsrSelection& selection) {
  QsrSelection& reference = scratch.reference;
  CPFLOC_RETURN_IF_ERROR(SelectWithSpatialReconfiguration(pool, vfc, vfc_inferred, keypoints_xy,
                                                          image_width, image_height, options,
                                                          scratch, reference));
  selection.bin_matches = reference.bin_matches;
  selection.bin_quotas = reference.bin_quotas;
  selection.num_vfc = reference.num_vfc;
  selection.num_vfc_inferred = reference.num_vfc_inferred;
  selection.selected.clear();
  // scratch.vfc / vfc_inferred are still sorted best first by the QSR run.
  for (uint32_t i = 0; i < reference.num_vfc; ++i)
    selection.selected.push_back(scratch.vfc[i].index);
  for (uint32_t i = 0; i < reference.num_vfc_inferred; ++i) {
    selection.selected.push_back(scratch.vfc_inferred[i].index);
  }
  selection.bin_selected.assign(selection.bin_matches.size(), 0);
  const auto bin_of = [&](const std::vector<QsrScratch::Candidate>& list, uint32_t count) {
    for (uint32_t i = 0; i < count; ++i) selection.bin_selected[list[i].bin] += 1;
  };
  bin_of(scratch.vfc, reference.num_vfc);
  bin_of(scratch.vfc_inferred, reference.num_vfc_inferred);
  return Status::Ok();
}

}  // namespace cpfloc
