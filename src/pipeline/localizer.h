// The whole cascade for one query (METHOD.md online steps 1-11): quantize + embed, the
// filtering cascade (steps 2-8), the auxiliary pose with the principal focal length (step 9),
// the geometry-wise filter (step 10) and the final P3P pose (step 11).
//
// One Localizer per loaded model; Localize() is const and thread-safe (per-thread scratch
// buffers, reused across queries; no locks on the request path).
#pragma once

#include <memory>
#include <optional>
#include <span>

#include "geometry/camera_model.h"
#include "geometry/pose_constraint.h"
#include "index/hamming_embedding.h"
#include "index/quantizer.h"
#include "model/model.h"
#include "pipeline/localization_result.h"
#include "pipeline/localizer_options.h"
#include "pipeline/query.h"
#include "util/status.h"

namespace cpfloc {

class Localizer {
 public:
  // Errors: invalid options; options whose signature_bits differ from the model's.
  static StatusOr<std::unique_ptr<Localizer>> Create(std::shared_ptr<const Model> model,
                                                     const LocalizerOptions& options = {});

  // A query that cannot be localized (too few matches, no pose, < min_inliers) is a successful
  // call with result.success == false and a failure_reason; a malformed query is an
  // InvalidArgument error naming the field.
  StatusOr<LocalizationResult> Localize(const QueryView& query) const {
    return Localize(query, options_);
  }
  // Per-request options (e.g. a request's overrides); the model-dependent ones must match.
  // A query with a prior (query.prior): FailedPrecondition on a model without the image-centre
  // index (format version 1), InvalidArgument for a malformed prior; result.prior says what the
  // prior did.
  StatusOr<LocalizationResult> Localize(const QueryView& query,
                                        const LocalizerOptions& options) const;

  const LocalizerOptions& options() const { return options_; }
  const Model& model() const { return *model_; }
  const std::shared_ptr<const Model>& model_handle() const { return model_; }

 private:
  Localizer(std::shared_ptr<const Model> model, const LocalizerOptions& options,
            Quantizer quantizer, HammingEmbedder embedder)
      : model_(std::move(model)),
        options_(options),
        quantizer_(std::move(quantizer)),
        embedder_(std::move(embedder)) {}

  // Step 1 (quantization, embedding, the zero-descriptor scan) into the calling thread's
  // scratch, where the attempts below read it.
  struct EmbeddedQuery {
    double quantization_ms = 0;
    double embedding_ms = 0;
    double keypoints_ms = 0;
    double total_ms = 0;
    size_t num_zero_descriptors = 0;
  };
  StatusOr<EmbeddedQuery> EmbedQuery(const QueryView& query, const LocalizerOptions& options) const;

  // Steps 2-11 once on the thread's step-1 output: voting restricted to `allowed_images` (empty:
  // all), step 2's tau widened by up to `hamming_slack` bits inside their region
  // (filtering/prior_region_matching.h; 0: tau everywhere) and RANSAC limited to poses
  // `constraint` admits (nullptr: any). total_ms excludes step 1.
  StatusOr<LocalizationResult> Attempt(const QueryView& query, const LocalizerOptions& options,
                                       const EmbeddedQuery& embedded,
                                       const std::optional<CameraModel>& camera,
                                       const std::optional<CameraModel>& request_camera,
                                       std::span<const uint8_t> allowed_images,
                                       const PoseConstraint* constraint,
                                       uint32_t hamming_slack) const;

  std::shared_ptr<const Model> model_;
  LocalizerOptions options_;
  Quantizer quantizer_;
  HammingEmbedder embedder_;
};

}  // namespace cpfloc
