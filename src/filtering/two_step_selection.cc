#include "filtering/two_step_selection.h"

#include <cmath>
#include <limits>

#include "filtering/feature_scoring.h"

namespace cpfloc {
namespace {
constexpr uint32_t kNotTop = std::numeric_limits<uint32_t>::max();
}  // namespace

void SelectTwoStep(std::span<Match> pool, const VisibilityView& visibility,
                   std::span<const ImageVote> top_k_images, std::span<const uint32_t> confident,
                   double confidence_threshold, TwoStepScratch& scratch,
                   TwoStepSelection& selection, const MatchVisibility* gathered) {
  selection.vfc.clear();
  selection.vnfc.clear();
  selection.vfc_inferred.clear();
  selection.image_counts.clear();

  const uint32_t num_images = visibility.num_images;
  if (scratch.image_slot.size() != num_images) scratch.image_slot.assign(num_images, kNotTop);
  for (size_t r = 0; r < top_k_images.size(); ++r) {
    const uint32_t image = top_k_images[r].image_id;
    selection.image_counts.push_back({image, 0, 0});
    if (image < num_images) scratch.image_slot[image] = static_cast<uint32_t>(r);
  }

  // The images of pool match `index`: gathered, or from the graph.
  const auto for_each_image = [&](uint32_t index, auto&& f) {
    if (gathered != nullptr) {
      gathered->ForEachImage(index, f);
    } else if (pool[index].point_id < visibility.num_points) {
      visibility.ForEachImage(pool[index].point_id, f);
    }
  };

  // Step one: split VC and count, per top-k image, the VFC / VNFC matches it sees.
  for (uint32_t index : confident) {
    Match& m = pool[index];
    m.updated_score = m.score;
    const bool is_vfc = IsFeatureConfident(m, confidence_threshold);
    (is_vfc ? selection.vfc : selection.vnfc).push_back(index);
    for_each_image(index, [&](uint32_t image) {
      if (image >= num_images || scratch.image_slot[image] == kNotTop) return;
      ImageMatchCounts& c = selection.image_counts[scratch.image_slot[image]];
      (is_vfc ? c.num_vfc : c.num_vnfc) += 1;
    });
  }

  // Step two: promote VNFC matches by the VFC share of the top images that see their point.
  const double half_alpha = 0.5 * confidence_threshold;
  for (uint32_t index : selection.vnfc) {
    Match& m = pool[index];
    double promotion = 0.0;
    for_each_image(index, [&](uint32_t image) {
      if (image >= num_images || scratch.image_slot[image] == kNotTop) return;
      const ImageMatchCounts& c = selection.image_counts[scratch.image_slot[image]];
      promotion += half_alpha * std::log1p(static_cast<double>(c.num_vfc) / c.num_vnfc);
    });
    m.updated_score = m.score + promotion;
    if (m.updated_score >= confidence_threshold) selection.vfc_inferred.push_back(index);
  }

  for (const ImageVote& v : top_k_images) {
    if (v.image_id < num_images) scratch.image_slot[v.image_id] = kNotTop;
  }
}

void SelectAllVisibilityConfident(std::span<const uint32_t> confident,
                                  TwoStepSelection& selection) {
  selection.vfc.assign(confident.begin(), confident.end());
  selection.vnfc.clear();
  selection.vfc_inferred.clear();
  selection.image_counts.clear();
}

}  // namespace cpfloc
