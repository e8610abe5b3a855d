// Localization with the full-descriptor baseline (Active-Search-style direct 2D-3D matching
// without its prioritisation): each query descriptor is assigned to its word, matched to the
// nearest (point, word) mean descriptor of that word by L2 distance, kept when it passes Lowe's
// ratio test against the second nearest of the same word, and the matches go to the same RANSAC
// as the cascade's final stage (P3P with a known focal, P4Pf otherwise) and the same refinement.
#pragma once

#include <memory>

#include "baseline/full_descriptor_model.h"
#include "index/quantizer.h"
#include "pipeline/localization_result.h"
#include "pipeline/localizer_options.h"
#include "pipeline/query.h"
#include "util/status.h"

namespace cpfloc {

struct FullDescriptorOptions {
  // Lowe's ratio on L2 distances, nearest / second nearest within the query's word. 0.8 is
  // Lowe's value and the one Active Search uses for 2D-3D matching. A word with a single entry
  // gives no second neighbour; its match is rejected (no evidence of distinctiveness).
  double ratio = 0.8;
  // Focal mode, principal point, coarse probes and the pose stage: the final RANSAC's
  // iterations, inlier threshold, confidence, seed, minimum inliers and refinement are those of
  // the cascade (options.pose.final_*); the auxiliary / PFL / geometry-filter settings are unused.
  LocalizerOptions localizer;

  Status Validate() const;
};

class FullDescriptorLocalizer {
 public:
  static StatusOr<std::unique_ptr<FullDescriptorLocalizer>> Create(
      std::shared_ptr<const FullDescriptorModel> model, const FullDescriptorOptions& options = {});

  // Same contract as Localizer::Localize: a query that cannot be localized is a successful call
  // with success == false and a reason; cascade.num_matches / num_ratio_test_passed count the
  // word matches and the ratio-test survivors. Thread-safe.
  StatusOr<LocalizationResult> Localize(const QueryView& query) const;

  const FullDescriptorModel& model() const { return *model_; }

 private:
  FullDescriptorLocalizer(std::shared_ptr<const FullDescriptorModel> model,
                          const FullDescriptorOptions& options, Quantizer quantizer)
      : model_(std::move(model)), options_(options), quantizer_(std::move(quantizer)) {}

  std::shared_ptr<const FullDescriptorModel> model_;
  FullDescriptorOptions options_;
  Quantizer quantizer_;
};

}  // namespace cpfloc
