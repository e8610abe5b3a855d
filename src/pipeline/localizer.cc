#include "pipeline/localizer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <span>

#include "filtering/feature_scoring.h"
#include "filtering/filter_cascade.h"
#include "geometry/camera_model.h"
#include "index/parallel_for.h"
#include "pipeline/auxiliary_pose.h"
#include "pipeline/final_pose.h"
#include "pipeline/geometry_filter.h"
#include "pipeline/location_prior.h"
#include "pipeline/pose_finalization.h"
#include "util/timer.h"

namespace cpfloc {
namespace {

// Per-thread buffers reused by every query of every Localizer on that thread.
struct LocalizerScratch {
  QuantizerScratch quantizer;
  std::vector<uint32_t> words;
  std::vector<uint64_t> signatures;
  CascadeScratch cascade;
  CascadeResult cascade_result;
  std::vector<Eigen::Vector2d> centred_keypoints;  // per query keypoint (NaN where not needed)
  std::vector<uint32_t> needed_keypoints;          // the query indices the pose stages read
  std::vector<uint8_t> keypoint_needed;            // per query keypoint: in needed_keypoints
  std::vector<Eigen::Vector2d> points2d;           // a stage's correspondences
  std::vector<Eigen::Vector3d> points3d;
  std::vector<uint32_t> keypoint_ids;              // their query keypoints
  std::vector<Eigen::Vector2d> pool2d;             // step 10 input's correspondences
  std::vector<Eigen::Vector3d> pool3d;
  std::vector<uint32_t> pool_keypoint_ids;
  std::vector<uint32_t> whole_pool;                // 0 .. |M| - 1 (geometry_filter_whole_pool)
  std::vector<uint64_t> region_points;             // a prior's points, one bit each (its slack)
};

LocalizerScratch& ThreadScratch() {
  thread_local LocalizerScratch scratch;
  return scratch;
}

Eigen::Vector3d LocalPoint(const PointsView& points, uint32_t point) {
  const float* p = points.offsets_xyz.data() + 3ull * point;
  return {p[0], p[1], p[2]};
}

Eigen::Vector2d PixelOf(const QueryView& query, uint32_t i) {
  return {query.keypoints_xy[2 * i], query.keypoints_xy[2 * i + 1]};
}

// The request's camera with its focal replaced by `focal` (fx, fy scaled together), so that
// distortion can be removed once the focal has been estimated.
StatusOr<CameraModel> CameraWithFocal(const QueryView& query, double focal) {
  std::vector<double> params = query.intrinsics->params;
  const int id = query.intrinsics->colmap_model_id;
  const bool has_fx_fy = id == 1 || id == 4 || id == 6;  // PINHOLE, OPENCV, FULL_OPENCV
  if (params.empty() || (has_fx_fy && params.size() < 2)) {
    return InvalidArgumentError("intrinsics: too few parameters");
  }
  if (has_fx_fy) {
    const double scale = focal / (0.5 * (params[0] + params[1]));
    params[0] *= scale;
    params[1] *= scale;
  } else {
    params[0] = focal;
  }
  return CameraModel::Create(id, static_cast<int>(query.image_width),
                             static_cast<int>(query.image_height), params);
}

// Centred (and, with a known camera, undistorted) pixels of the keypoints the pose stages read:
// those of the QSR selection and of step 10's input. Undistortion is iterative, and doing it for
// all keypoints cost ~1 ms of a castle query.
void CentreNeededKeypoints(const QueryView& query, const CascadeResult& cascade,
                           std::span<const uint32_t> step10_matches,
                           const std::optional<CameraModel>& camera,
                           const std::optional<CameraModel>& request_camera,
                           UnknownFocalPrincipalPoint principal_point, LocalizerScratch& scratch) {
  scratch.centred_keypoints.assign(query.num_features(),
                                   Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN()));
  // Ascending and distinct, by a flag per keypoint (the whole pool lists most keypoints several
  // times: a flag pass is O(n) where sorting them was the stage's largest cost).
  scratch.keypoint_needed.assign(query.num_features(), 0);
  for (const std::span<const uint32_t> list : {std::span<const uint32_t>(cascade.selection), step10_matches}) {
    for (uint32_t m : list) scratch.keypoint_needed[cascade.matches[m].query_index] = 1;
  }
  scratch.needed_keypoints.clear();
  for (uint32_t i = 0; i < scratch.keypoint_needed.size(); ++i) {
    if (scratch.keypoint_needed[i] != 0) scratch.needed_keypoints.push_back(i);
  }
  if (camera) {
    const double focal = camera->mean_focal();
    // A keypoint whose undistortion fails stays NaN: the pose stages skip it.
    for (uint32_t i : scratch.needed_keypoints) {
      if (const auto normalized = camera->ImageToNormalized(PixelOf(query, i))) {
        scratch.centred_keypoints[i] = *normalized * focal;
      }
    }
    return;
  }
  // Unknown focal: only pixel offsets from the principal point (no undistortion, which would
  // need the focal). The principal point is the image centre (METHOD.md step 9) unless the
  // request's intrinsics give it and the options allow using it.
  Eigen::Vector2d centre(0.5 * query.image_width, 0.5 * query.image_height);
  if (request_camera && principal_point == UnknownFocalPrincipalPoint::kFromIntrinsics) {
    centre = request_camera->principal_point();
  }
  for (uint32_t i : scratch.needed_keypoints) scratch.centred_keypoints[i] = PixelOf(query, i) - centre;
}

// Unknown focal with the request's principal point and distortion: once f is estimated the
// needed keypoints can be undistorted (distortion acts on coordinates divided by f).
Status UndistortWithEstimatedFocal(const QueryView& query, double focal, LocalizerScratch& scratch) {
  CPFLOC_ASSIGN_OR_RETURN(const CameraModel estimated, CameraWithFocal(query, focal));
  if (!estimated.has_distortion()) return Status::Ok();
  for (uint32_t i : scratch.needed_keypoints) {
    const auto normalized = estimated.ImageToNormalized(PixelOf(query, i));
    scratch.centred_keypoints[i] = normalized ? Eigen::Vector2d(*normalized * focal)
                                              : Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  }
  return Status::Ok();
}

// The correspondences of `match_indices` (indices into cascade.matches): centred keypoints,
// local-frame points and the keypoints' indices.
void GatherCorrespondences(const CascadeResult& cascade, std::span<const uint32_t> match_indices,
                           const PointsView& points,
                           const std::vector<Eigen::Vector2d>& centred_keypoints,
                           std::vector<Eigen::Vector2d>* points2d,
                           std::vector<Eigen::Vector3d>* points3d,
                           std::vector<uint32_t>* keypoint_ids) {
  points2d->clear();
  points3d->clear();
  keypoint_ids->clear();
  // The points are random reads into the model (12 B each, 22 MB at Dubrovnik size): prefetched
  // far enough ahead to cover a memory latency (an iteration takes a few ns).
  constexpr size_t kAhead = 48;
  for (size_t k = 0; k < match_indices.size(); ++k) {
    if (k + kAhead < match_indices.size()) {
      __builtin_prefetch(points.offsets_xyz.data() + 3ull * cascade.matches[match_indices[k + kAhead]].point_id);
    }
    const Match& match = cascade.matches[match_indices[k]];
    const Eigen::Vector2d& keypoint = centred_keypoints[match.query_index];
    if (!keypoint.allFinite()) continue;  // undistortion failed: rejected (the geometry filter's
                                          // projection test drops such keypoints by itself)
    points2d->push_back(keypoint);
    points3d->push_back(LocalPoint(points, match.point_id));
    keypoint_ids->push_back(match.query_index);
  }
}

// LocalizerOptions::quantizer_search as the quantizer's enum.
Int8Search QuantizerSearch(const LocalizerOptions& options) {
  switch (options.quantizer_search) {
    case 0: return Int8Search::kCandidates;
    case 1: return Int8Search::kFusedRow;
    case 2: return Int8Search::kAllPanels;
    default: return Int8Search::kIntegral;
  }
}

}  // namespace

StatusOr<std::unique_ptr<Localizer>> Localizer::Create(std::shared_ptr<const Model> model,
                                                       const LocalizerOptions& options) {
  if (model == nullptr) return InvalidArgumentError("Localizer needs a model");
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  if (options.cascade.signature_bits != model->signature_bits()) {
    return InvalidArgumentError(
        "options signature_bits is " + std::to_string(options.cascade.signature_bits) +
        " but model " + model->path() + " has B = " + std::to_string(model->signature_bits()) +
        " (the sf0 preset needs a 128-bit model)");
  }
  QuantizerOptions quantizer_options;
  quantizer_options.coarse_probes = options.coarse_probes;
  CPFLOC_ASSIGN_OR_RETURN(Quantizer quantizer, Quantizer::Create(model->vocabulary(), quantizer_options));
  CPFLOC_ASSIGN_OR_RETURN(HammingEmbedder embedder, HammingEmbedder::Create(model->hamming_embedding()));
  return std::unique_ptr<Localizer>(
      new Localizer(std::move(model), options, std::move(quantizer), std::move(embedder)));
}

StatusOr<LocalizationResult> Localizer::Localize(const QueryView& query,
                                                 const LocalizerOptions& options) const {
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  if (options.cascade.signature_bits != model_->signature_bits()) {
    return InvalidArgumentError("options signature_bits is " +
                                std::to_string(options.cascade.signature_bits) +
                                "; the model has " + std::to_string(model_->signature_bits()));
  }
  CPFLOC_RETURN_IF_ERROR(ValidateQuery(query, options.max_features, options.max_image_dimension));

  // The request's camera, validated once; the pose stages use its focal unless the focal is
  // treated as unknown.
  std::optional<CameraModel> request_camera;
  if (query.intrinsics != nullptr) {
    auto created = CameraModel::Create(query.intrinsics->colmap_model_id,
                                       static_cast<int>(query.image_width),
                                       static_cast<int>(query.image_height),
                                       query.intrinsics->params);
    if (!created.ok()) return created.status().WithContext("intrinsics");
    request_camera = std::move(created).value();
  }
  std::optional<CameraModel> camera;
  if (request_camera && options.focal_mode != FocalMode::kUnknown) {
    camera = request_camera;
  } else if (options.focal_mode == FocalMode::kKnown) {
    return InvalidArgumentError("focal mode is 'known' but the query carries no intrinsics");
  }

  if (query.prior == nullptr) {
    CPFLOC_ASSIGN_OR_RETURN(const EmbeddedQuery embedded, EmbedQuery(query, options));
    CPFLOC_ASSIGN_OR_RETURN(LocalizationResult result,
                            Attempt(query, options, embedded, camera, request_camera, {}, nullptr, 0));
    result.pose.total_ms += embedded.total_ms;
    return result;
  }

  // Beyond the paper (issue 15): a pose prior restricts voting to the images within its radius
  // and RANSAC to poses it admits; a failed restricted attempt falls back to the global search.
  CPFLOC_RETURN_IF_ERROR(ValidateLocationPrior(*query.prior));
  const ImageCentreIndexView& index = model_->image_centre_index();
  if (index.empty()) {
    return FailedPreconditionError(
        "prior: model " + model_->path() + " (format version " +
        std::to_string(model_->format_version()) +
        ") has no image-centre index; rebuild it with `cpfloc build` of this version to use priors");
  }
  const PointsView& points = model_->points();
  const PoseConstraint constraint = ToPoseConstraint(*query.prior, points.origin);
  thread_local std::vector<uint8_t> allowed;
  allowed.assign(model_->num_images(), 0);
  size_t kept = 0;
  index.ForEachWithin(constraint.centre, constraint.radius, [&](uint32_t image) {
    allowed[image] = 1;
    ++kept;
  });
  PriorDiagnostics prior;
  prior.given = true;
  prior.images_kept = kept;
  if (kept == 0 && !options.prior.fallback_to_global) {
    LocalizationResult result;
    result.prior = prior;
    result.prior.matched_no_image = true;
    result.failure_reason = result.prior.restricted_failure =
        "prior: no map image within " + std::to_string(query.prior->radius_m) + " m of the prior position";
    return result;
  }
  // Step 1 once, now that an attempt will run: every attempt below (prior-restricted, widened,
  // global) reuses its words and signatures.
  CPFLOC_ASSIGN_OR_RETURN(const EmbeddedQuery embedded, EmbedQuery(query, options));
  if (kept == 0) {
    prior.matched_no_image = true;
    prior.restricted_failure = "prior: no map image within " + std::to_string(query.prior->radius_m) +
                               " m of the prior position";
  } else {
    // Step 2's slack inside the region: on the first restricted attempt, or (the default) only
    // on a second one after the first, at tau, failed.
    // The slack that widens tau (none under baseline voting or at tau = B): a retry without it
    // would repeat the first attempt.
    const uint32_t slack = EffectivePriorHammingSlack(options.cascade, options.prior.hamming_slack);
    const bool slack_first = slack > 0 && !options.prior.slack_on_failure_only;
    CPFLOC_ASSIGN_OR_RETURN(LocalizationResult restricted,
                            Attempt(query, options, embedded, camera, request_camera, allowed,
                                    &constraint, slack_first ? slack : 0));
    if (!restricted.success && slack > 0 && !slack_first) {
      const double first_ms = restricted.pose.total_ms;
      CPFLOC_ASSIGN_OR_RETURN(restricted, Attempt(query, options, embedded, camera, request_camera,
                                                  allowed, &constraint, slack));
      restricted.pose.total_ms += first_ms;  // the query's time includes the failed attempt
      prior.slack_retry = true;
    }
    if (restricted.success || !options.prior.fallback_to_global) {
      restricted.prior = prior;
      restricted.prior.used = true;
      if (!restricted.success) restricted.prior.restricted_failure = restricted.failure_reason;
      restricted.pose.total_ms += embedded.total_ms;
      return restricted;
    }
    prior.restricted_failure = restricted.failure_reason;
    prior.restricted_ms = restricted.pose.total_ms;
  }
  CPFLOC_ASSIGN_OR_RETURN(LocalizationResult global,
                          Attempt(query, options, embedded, camera, request_camera, {}, nullptr, 0));
  prior.fell_back = true;
  // The query's time includes step 1 and the failed attempts.
  global.pose.total_ms += embedded.total_ms + prior.restricted_ms;
  global.prior = prior;
  return global;
}

StatusOr<Localizer::EmbeddedQuery> Localizer::EmbedQuery(const QueryView& query,
                                                          const LocalizerOptions& options) const {
  Timer total;
  LocalizerScratch& scratch = ThreadScratch();
  EmbeddedQuery embedded;
  const size_t n = query.num_features();

  // Step 1: quantize + embed.
  Timer step;
  scratch.words.resize(n);
  scratch.signatures.resize(n * embedder_.words_per_signature());
  // The quantizer (and its copy of the centroids) is built once per localizer; the probes are
  // the request's.
  // With intra_query_threads > 1 the descriptors are split into contiguous chunks, each
  // quantized and embedded on its own thread (words and signatures do not depend on the split).
  constexpr size_t kMinChunk = 256;  // fewer descriptors per thread cost more than they save
  const size_t chunks = std::min<size_t>(options.intra_query_threads, std::max<size_t>(1, n / kMinChunk));
  const uint32_t words_per_signature = embedder_.words_per_signature();
  std::vector<Status> chunk_status(chunks);
  auto for_chunks = [&](auto&& f) {
    index_internal::ParallelFor(chunks, static_cast<int>(chunks), [&](size_t c, int) {
      chunk_status[c] = f(n * c / chunks, n * (c + 1) / chunks);
    });
    for (const Status& s : chunk_status) CPFLOC_RETURN_IF_ERROR(s);
    return Status::Ok();
  };
  CPFLOC_RETURN_IF_ERROR(for_chunks([&](size_t begin, size_t end) {
    thread_local QuantizerScratch worker_scratch;
    QuantizerScratch& qs = chunks == 1 ? scratch.quantizer : worker_scratch;
    return quantizer_.AssignBatch(query.descriptors.subspan(begin * 128), end - begin,
                                  std::span<uint32_t>(scratch.words).subspan(begin), &qs,
                                  options.coarse_probes,
                                  QuantizerSearch(options));
  }));
  embedded.quantization_ms = step.ElapsedMs();
  step.Restart();
  CPFLOC_RETURN_IF_ERROR(for_chunks([&](size_t begin, size_t end) {
    return embedder_.ComputeSignatures(
        std::span<const uint32_t>(scratch.words).subspan(begin, end - begin),
        query.descriptors.subspan(begin * 128), end - begin,
        std::span<uint64_t>(scratch.signatures).subspan(begin * words_per_signature));
  }));
  embedded.embedding_ms = step.ElapsedMs();
  step.Restart();
  // An all-zero row is no descriptor (ValidateQuery allows a few): it matches nothing.
  for (size_t i = 0; i < n; ++i) {
    if (IsZeroDescriptor(query.descriptors.data() + i * 128)) {
      scratch.words[i] = kNoWord;
      ++embedded.num_zero_descriptors;
    }
  }
  embedded.keypoints_ms = step.ElapsedMs();
  embedded.total_ms = total.ElapsedMs();
  return embedded;
}

StatusOr<LocalizationResult> Localizer::Attempt(const QueryView& query,
                                                const LocalizerOptions& options,
                                                const EmbeddedQuery& embedded,
                                                const std::optional<CameraModel>& camera,
                                                const std::optional<CameraModel>& request_camera,
                                                std::span<const uint8_t> allowed_images,
                                                const PoseConstraint* constraint,
                                                uint32_t hamming_slack) const {
  Timer total;
  LocalizerScratch& scratch = ThreadScratch();
  LocalizationResult result;
  result.pose.quantization_ms = embedded.quantization_ms;
  result.pose.embedding_ms = embedded.embedding_ms;
  result.pose.keypoints_ms = embedded.keypoints_ms;
  const size_t num_zero_descriptors = embedded.num_zero_descriptors;
  Timer step;

  // Steps 2-4 once. With a prior's slack, step 2 first marks the points the prior's images see
  // (counted in its time).
  std::span<const uint64_t> region_points;
  const bool region_matching = !allowed_images.empty() && options.prior.region_matching;
  if (!allowed_images.empty() && (hamming_slack > 0 || region_matching)) {
    if (!model_->image_point_index().empty()) {
      MarkRegionPoints(model_->image_point_index(), allowed_images, model_->num_points(),
                       scratch.region_points);
    } else {
      MarkRegionPoints(model_->visibility(), allowed_images, scratch.region_points);
    }
    region_points = scratch.region_points;
  }
  const double region_ms = step.ElapsedMs();
  const CascadeQuery cascade_query{scratch.words, scratch.signatures, query.keypoints_xy,
                                   query.image_width, query.image_height, allowed_images,
                                   region_points, hamming_slack, region_matching};
  CascadeResult& cascade = scratch.cascade_result;
  CascadeOptions cascade_options = options.cascade;
  cascade_options.matching_threads = options.intra_query_threads;
  CPFLOC_RETURN_IF_ERROR(RunMatchingStages(model_->inverted_file(), cascade_query, cascade_options,
                                           scratch.cascade, cascade));
  cascade.diagnostics.matching_ms += region_ms;
  // Beyond the paper: the lowered alpha (CascadeOptions::min_feature_confident), from the start
  // or only after the paper's alpha failed (lower_alpha_on_failure_only).
  const double alpha = cascade_options.confidence_threshold;
  const double lowered_alpha = AdaptConfidenceThreshold(
      cascade.matches, alpha, cascade_options.min_feature_confident, scratch.cascade.scores);
  const bool retry_lowered = options.lower_alpha_on_failure_only && lowered_alpha < alpha;
  const LocalizationResult after_step_1 = std::move(result);

  // Steps 5-8 at `used_alpha`, then steps 9-11 and the refinement.
  auto from_voting = [&](double used_alpha, bool retry) -> StatusOr<LocalizationResult> {
    LocalizationResult result = after_step_1;
    CPFLOC_RETURN_IF_ERROR(RunSelectionStages(model_->visibility(), cascade_query, cascade_options,
                                              used_alpha, scratch.cascade, cascade));
    result.cascade = cascade.diagnostics;
    result.cascade.num_zero_descriptors = num_zero_descriptors;

    // Steps 9-11 and the refinement, each its own function (pipeline/auxiliary_pose.h,
    // geometry_filter.h, final_pose.h); this function only moves data between them.
    PoseStageOptions po = options.pose;
    if (retry && options.lowered_alpha_auxiliary_ransac_iterations > 0) {
      po.auxiliary_ransac_iterations = options.lowered_alpha_auxiliary_ransac_iterations;
    }
    if (retry && options.lowered_alpha_focal_grid_step > 0.0) {
      po.focal_grid_step = options.lowered_alpha_focal_grid_step;
      po.focal_grid_iterations = options.lowered_alpha_focal_grid_iterations;
    }
    const PointsView& points = model_->points();
    result.pose.focal_known = camera.has_value();
    auto fail = [&](std::string reason) { return Failed(std::move(reason), total.ElapsedMs(), &result); };

    // Step 10's input: M^{d(k1)} (the paper) or the whole pool M.
    std::span<const uint32_t> step10_matches = cascade.visibility_pool;
    if (po.geometry_filter_whole_pool) {
      scratch.whole_pool.resize(cascade.matches.size());
      std::iota(scratch.whole_pool.begin(), scratch.whole_pool.end(), 0u);
      step10_matches = scratch.whole_pool;
    }
    // Centred (and, with intrinsics, undistorted) keypoints in pixels of the pose stages' focal,
    // only for the keypoints of the QSR selection and of step 10's input.
    step.Restart();
    CentreNeededKeypoints(query, cascade, step10_matches, camera, request_camera,
                          options.principal_point, scratch);
    result.pose.keypoints_ms += step.ElapsedMs();

    // Step 9: auxiliary pose on the QSR selection, with the principal focal length.
    step.Restart();
    GatherCorrespondences(cascade, cascade.selection, points, scratch.centred_keypoints,
                          &scratch.points2d, &scratch.points3d, &scratch.keypoint_ids);
    std::optional<double> known_focal;
    if (camera) known_focal = camera->mean_focal();
    const double max_dimension = std::max(query.image_width, query.image_height);
    CPFLOC_ASSIGN_OR_RETURN(AuxiliaryPose aux,
                            EstimateAuxiliaryPose(scratch.points2d, scratch.points3d,
                                                  scratch.keypoint_ids, known_focal, max_dimension,
                                                  po, constraint));
    result.pose.auxiliary_iterations = aux.iterations;
    result.pose.auxiliary_lo_runs = aux.lo_runs;
    result.pose.auxiliary_focal_grid_iterations = aux.focal_grid_iterations;
    result.pose.auxiliary_focal_grid = aux.focal_grid;
    if (!aux.success) return fail(aux.failure_reason);
    PoseStageTrace& trace = result.pose_trace;
    if (options.record_pose_trace) {
      trace.auxiliary_points2d = scratch.points2d;
      trace.auxiliary_points3d = scratch.points3d;
      trace.auxiliary_keypoint_ids = scratch.keypoint_ids;
    }
    // Unknown focal with the request's distortion: P4Pf fits a pinhole, so step 9 runs again on
    // its selection undistorted with the first pass's f (the distortion acts on coordinates
    // divided by f; an f a few % off moves them by a few % of the distortion: second order).
    const bool distorted = !camera && request_camera && request_camera->has_distortion() &&
                           options.principal_point == UnknownFocalPrincipalPoint::kFromIntrinsics;
    if (distorted && po.pfl_undistort_selection) {
      CPFLOC_RETURN_IF_ERROR(UndistortWithEstimatedFocal(query, aux.focal, scratch));
      GatherCorrespondences(cascade, cascade.selection, points, scratch.centred_keypoints,
                            &scratch.points2d, &scratch.points3d, &scratch.keypoint_ids);
      CPFLOC_ASSIGN_OR_RETURN(AuxiliaryPose undistorted,
                              EstimateAuxiliaryPose(scratch.points2d, scratch.points3d,
                                                    scratch.keypoint_ids, known_focal, max_dimension,
                                                    po, constraint));
      result.pose.auxiliary_undistorted = undistorted.success;
      // A second pass that finds nothing keeps the first (its pose is on the distorted keypoints,
      // as without the second pass).
      if (undistorted.success) aux = std::move(undistorted);
    }
    result.pose.auxiliary_inliers = aux.num_inliers;
    for (const auto& h : aux.hypotheses) {
      result.pose.pfl_hypothesis_focals.push_back(h.focal);
      result.pose.pfl_hypothesis_inliers.push_back(h.num_inliers);
    }
    const double focal = aux.focal;
    result.pose.principal_focal_length = focal;
    if (options.record_pose_trace) {
      trace.recorded = true;
      trace.local_origin = Eigen::Vector3d(points.origin[0], points.origin[1], points.origin[2]);
      trace.auxiliary_cam_from_local = aux.cam_from_local;
      for (const auto& h : aux.hypotheses) trace.pfl_hypothesis_poses.push_back(h.cam_from_world);
    }
    result.pose.auxiliary_pose_ms = step.ElapsedMs();

    // With an unknown focal but a known principal point and distortion, the keypoints can be
    // undistorted now that f is estimated (distortion acts on coordinates divided by f).
    if (!camera && query.intrinsics != nullptr &&
        options.principal_point == UnknownFocalPrincipalPoint::kFromIntrinsics) {
      step.Restart();
      CPFLOC_RETURN_IF_ERROR(UndistortWithEstimatedFocal(query, focal, scratch));
      result.pose.keypoints_ms += step.ElapsedMs();
    }

    // Step 10: geometry-wise filter of its input under the aux pose.
    step.Restart();
    GatherCorrespondences(cascade, step10_matches, points, scratch.centred_keypoints,
                          &scratch.pool2d, &scratch.pool3d, &scratch.pool_keypoint_ids);
    const GeometryFilterResult filtered =
        FilterByGeometry(aux.cam_from_local, focal, scratch.pool2d, scratch.pool3d, po);
    result.pose.num_geometry_filtered = filtered.kept.size();
    result.pose.geometry_filter_ms = step.ElapsedMs();
    if (!filtered.success) return fail(filtered.failure_reason);

    // Step 11: final P3P RANSAC with focal f.
    step.Restart();
    scratch.points2d.clear();
    scratch.points3d.clear();
    scratch.keypoint_ids.clear();
    for (uint32_t k : filtered.kept) {
      scratch.points2d.push_back(scratch.pool2d[k]);
      scratch.points3d.push_back(scratch.pool3d[k]);
      scratch.keypoint_ids.push_back(scratch.pool_keypoint_ids[k]);
    }
    if (options.record_pose_trace) {
      trace.final_points2d = scratch.points2d;
      trace.final_points3d = scratch.points3d;
      trace.final_keypoint_ids = scratch.keypoint_ids;
    }
    CPFLOC_ASSIGN_OR_RETURN(FinalPose final_pose,
                            EstimateFinalPose(scratch.points2d, scratch.points3d,
                                              scratch.keypoint_ids, focal, po, constraint));
    result.pose.final_iterations = final_pose.iterations;
    result.pose.final_lo_runs = final_pose.lo_runs;
    result.pose.final_pose_ms = step.ElapsedMs();
    if (!final_pose.success) return fail(final_pose.failure_reason);

    // Beyond the paper: refinement of the final pose (and of f when it was estimated).
    if (po.refine_final_pose) {
      step.Restart();
      CPFLOC_ASSIGN_OR_RETURN(
          const RefinementResult refinement,
          RefineFinalPose(scratch.points2d, scratch.points3d, po.refine_focal && !camera,
                          max_dimension, po, &final_pose));
      result.pose.refined = refinement.kept;
      result.pose.refinement_rejection = refinement.rejection;
      result.pose.refinement_ms = step.ElapsedMs();
      if (constraint != nullptr && !constraint->Admits(final_pose.cam_from_local)) {
        return fail("refinement: the refined pose contradicts the prior");
      }
    }
    result.pose.final_inliers = final_pose.inliers.size();

    SetWorldPose(final_pose.cam_from_local, points.origin, final_pose.focal, &result);
    SetPoseUncertainty(final_pose.uncertainty, &result);
    result.num_inliers = final_pose.inliers.size();
    for (size_t i : final_pose.inliers) {
      const Match& match = cascade.matches[step10_matches[filtered.kept[i]]];
      result.inlier_query_indices.push_back(match.query_index);
      result.inlier_point_ids.push_back(match.point_id);
    }
    result.pose.total_ms = total.ElapsedMs();
    SetInlierVerdict(po.min_inliers, "final pose", &result);
    return result;
  };

  CPFLOC_ASSIGN_OR_RETURN(LocalizationResult first, from_voting(retry_lowered ? alpha : lowered_alpha, false));
  if (first.success || !retry_lowered) return first;
  CPFLOC_ASSIGN_OR_RETURN(LocalizationResult second, from_voting(lowered_alpha, true));
  second.cascade.lowered_alpha_retry = true;
  return second;
}

}  // namespace cpfloc
