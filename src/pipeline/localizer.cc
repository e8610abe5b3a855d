#include "pipeline/localizer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "filtering/filter_cascade.h"
#include "geometry/absolute_pose_estimators.h"
#include "geometry/camera_model.h"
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
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  std::vector<uint32_t> match_indices;  // indices into cascade_result.matches
};

LocalizerScratch& ThreadScratch() {
  thread_local LocalizerScratch scratch;
  return scratch;
}

Eigen::Vector3d LocalPoint(const PointsView& points, uint32_t point) {
  const float* p = points.offsets_xyz.data() + 3ull * point;
  return {p[0], p[1], p[2]};
}

// The aux pose of the principal-focal-length step (METHOD.md step 9): among the kept
// hypotheses with > ratio * best inliers, the one whose focal is the median.
const PoseHypothesis* PrincipalFocalHypothesis(const std::vector<PoseHypothesis>& hypotheses,
                                               double ratio, size_t max_hypotheses) {
  if (hypotheses.empty()) return nullptr;
  size_t best = 0;
  for (const auto& h : hypotheses) best = std::max(best, h.num_inliers);
  std::vector<const PoseHypothesis*> candidates;
  for (const auto& h : hypotheses) {
    if (static_cast<double>(h.num_inliers) > ratio * static_cast<double>(best)) candidates.push_back(&h);
  }
  if (candidates.size() > max_hypotheses) {
    std::stable_sort(candidates.begin(), candidates.end(),
                     [](const PoseHypothesis* a, const PoseHypothesis* b) {
                       return a->num_inliers > b->num_inliers;
                     });
    candidates.resize(max_hypotheses);
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const PoseHypothesis* a, const PoseHypothesis* b) { return a->focal < b->focal; });
  // The aux pose must be one of the hypotheses: for an even count, of the two middle ones the
  // one with more inliers (the lower one on a tie).
  const size_t upper = candidates.size() / 2, lower = (candidates.size() - 1) / 2;
  return candidates[upper]->num_inliers > candidates[lower]->num_inliers ? candidates[upper]
                                                                         : candidates[lower];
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
  Timer total;
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  if (options.cascade.signature_bits != model_->signature_bits()) {
    return InvalidArgumentError("options signature_bits is " +
                                std::to_string(options.cascade.signature_bits) +
                                "; the model has " + std::to_string(model_->signature_bits()));
  }
  // The quantizer (and its copy of the centroids) is built once per localizer.
  if (options.coarse_probes != options_.coarse_probes) {
    return InvalidArgumentError("coarse_probes is " + std::to_string(options.coarse_probes) +
                                "; this localizer quantizes with " +
                                std::to_string(options_.coarse_probes) +
                                " (fixed when the model is loaded)");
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

  LocalizerScratch& scratch = ThreadScratch();
  LocalizationResult result;
  const size_t n = query.num_features();

  // Step 1: quantize + embed.
  Timer step;
  scratch.words.resize(n);
  scratch.signatures.resize(n * embedder_.words_per_signature());
  CPFLOC_RETURN_IF_ERROR(quantizer_.AssignBatch(query.descriptors, n, scratch.words, &scratch.quantizer));
  result.pose.quantization_ms = step.ElapsedMs();
  step.Restart();
  CPFLOC_RETURN_IF_ERROR(embedder_.ComputeSignatures(scratch.words, query.descriptors, n, scratch.signatures));
  result.pose.embedding_ms = step.ElapsedMs();

  // Steps 2-8.
  const CascadeQuery cascade_query{scratch.words, scratch.signatures, query.keypoints_xy,
                                   query.image_width, query.image_height};
  CascadeResult& cascade = scratch.cascade_result;
  CPFLOC_RETURN_IF_ERROR(RunFilterCascade(model_->inverted_file(), model_->visibility(),
                                          cascade_query, options.cascade, scratch.cascade, cascade));
  result.cascade = cascade.diagnostics;

  // Centred (and, with intrinsics, undistorted) keypoints in pixels of the pose stages' focal.
  // Only the keypoints of the QSR selection and of the visibility pool are read from here on:
  // undistortion is iterative, and doing it for all keypoints cost ~1 ms of a castle query.
  const PoseStageOptions& po = options.pose;
  const double max_dimension = std::max(query.image_width, query.image_height);
  double focal = 0.0;
  scratch.centred_keypoints.assign(n, Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN()));
  scratch.needed_keypoints.clear();
  for (const std::vector<uint32_t>* list : {&cascade.selection, &cascade.visibility_pool}) {
    for (uint32_t m : *list) scratch.needed_keypoints.push_back(cascade.matches[m].query_index);
  }
  std::sort(scratch.needed_keypoints.begin(), scratch.needed_keypoints.end());
  scratch.needed_keypoints.erase(std::unique(scratch.needed_keypoints.begin(), scratch.needed_keypoints.end()),
                                 scratch.needed_keypoints.end());
  const auto pixel_of = [&](uint32_t i) {
    return Eigen::Vector2d(query.keypoints_xy[2 * i], query.keypoints_xy[2 * i + 1]);
  };
  if (camera) {
    focal = camera->mean_focal();
    // A keypoint whose undistortion fails stays NaN: the pose stages skip it.
    for (uint32_t i : scratch.needed_keypoints) {
      if (const auto normalized = camera->ImageToNormalized(pixel_of(i))) {
        scratch.centred_keypoints[i] = *normalized * focal;
      }
    }
  } else {
    // Unknown focal: only pixel offsets from the principal point (no undistortion, which would
    // need the focal). The principal point is the image centre (METHOD.md step 9) unless the
    // request's intrinsics give it and the options allow using it.
    Eigen::Vector2d centre(0.5 * query.image_width, 0.5 * query.image_height);
    if (request_camera &&
        options.principal_point == UnknownFocalPrincipalPoint::kFromIntrinsics) {
      centre = request_camera->principal_point();
    }
    for (uint32_t i : scratch.needed_keypoints) scratch.centred_keypoints[i] = pixel_of(i) - centre;
  }
  result.pose.focal_known = camera.has_value();

  const PointsView& points = model_->points();
  auto gather = [&](const std::vector<uint32_t>& match_indices) {
    scratch.points2d.clear();
    scratch.points3d.clear();
    for (uint32_t m : match_indices) {
      const Eigen::Vector2d& keypoint = scratch.centred_keypoints[cascade.matches[m].query_index];
      if (!keypoint.allFinite()) continue;  // undistortion failed: rejected (only in the selection;
                                            // the geometry filter already dropped them)
      scratch.points2d.push_back(keypoint);
      scratch.points3d.push_back(LocalPoint(points, cascade.matches[m].point_id));
    }
  };
  auto fail = [&](std::string reason) {
    result.success = false;
    result.failure_reason = std::move(reason);
    result.pose.total_ms = total.ElapsedMs();
    return result;
  };

  // Step 9: auxiliary pose on the QSR selection, with the principal focal length.
  step.Restart();
  RansacOptions aux_ransac;
  aux_ransac.max_iterations = po.auxiliary_ransac_iterations;
  aux_ransac.confidence = std::min(po.ransac_confidence, 1.0 - 1e-12);
  if (po.ransac_confidence >= 1.0) aux_ransac.min_iterations = po.auxiliary_ransac_iterations;
  aux_ransac.seed = po.ransac_seed;
  aux_ransac.enable_local_optimization = po.local_optimization;
  gather(cascade.selection);
  CameraPose aux_pose;
  if (camera) {
    if (scratch.points2d.size() < 3) {
      return fail("auxiliary pose: " + std::to_string(scratch.points2d.size()) +
                  " selected matches, need at least 3");
    }
    CPFLOC_ASSIGN_OR_RETURN(const AbsolutePoseResult aux,
                            EstimateAbsolutePose(scratch.points2d, scratch.points3d, focal,
                                                 aux_ransac, po.auxiliary_inlier_threshold_px));
    result.pose.auxiliary_iterations = aux.stats.iterations;
    if (!aux.success) return fail("auxiliary pose: RANSAC found no pose with inliers");
    aux_pose = aux.cam_from_world;
    result.pose.auxiliary_inliers = aux.num_inliers;
  } else {
    if (scratch.points2d.size() < 4) {
      return fail("auxiliary pose: " + std::to_string(scratch.points2d.size()) +
                  " selected matches, need at least 4");
    }
    P4PfOptions p4pf;
    p4pf.min_focal = po.min_focal_factor * max_dimension;
    p4pf.max_focal = po.max_focal_factor * max_dimension;
    aux_ransac.num_hypotheses_to_keep = po.principal_focal_length ? po.pfl_num_hypotheses : 1;
    if (po.principal_focal_length) {
      aux_ransac.min_iterations = std::max<size_t>(
          aux_ransac.min_iterations, std::min(po.pfl_min_iterations, po.auxiliary_ransac_iterations));
    }
    CPFLOC_ASSIGN_OR_RETURN(const AbsolutePoseResult aux,
                            EstimateAbsolutePoseUnknownFocal(scratch.points2d, scratch.points3d,
                                                             p4pf, aux_ransac,
                                                             po.auxiliary_inlier_threshold_px));
    result.pose.auxiliary_iterations = aux.stats.iterations;
    if (!aux.success) return fail("auxiliary pose: P4Pf RANSAC found no pose with inliers");
    aux_pose = aux.cam_from_world;
    focal = aux.focal;
    result.pose.auxiliary_inliers = aux.num_inliers;
    if (po.principal_focal_length) {
      const PoseHypothesis* principal =
          PrincipalFocalHypothesis(aux.hypotheses, po.pfl_inlier_ratio, po.pfl_num_hypotheses);
      if (principal != nullptr) {
        aux_pose = principal->cam_from_world;
        focal = principal->focal;
        result.pose.auxiliary_inliers = principal->num_inliers;
      }
      for (const auto& h : aux.hypotheses) {
        result.pose.pfl_hypothesis_focals.push_back(h.focal);
        result.pose.pfl_hypothesis_inliers.push_back(h.num_inliers);
      }
    }
  }
  result.pose.principal_focal_length = focal;
  result.pose.auxiliary_pose_ms = step.ElapsedMs();

  // With an unknown focal but a known principal point and distortion, the keypoints can be
  // undistorted now that f is estimated (distortion acts on coordinates divided by f).
  const bool undistort_with_estimate =
      !camera && query.intrinsics != nullptr &&
      options.principal_point == UnknownFocalPrincipalPoint::kFromIntrinsics;
  if (undistort_with_estimate) {
    CPFLOC_ASSIGN_OR_RETURN(const CameraModel estimated, CameraWithFocal(query, focal));
    if (estimated.has_distortion()) {
      for (uint32_t i : scratch.needed_keypoints) {
        const auto normalized = estimated.ImageToNormalized(pixel_of(i));
        scratch.centred_keypoints[i] =
            normalized ? Eigen::Vector2d(*normalized * focal)
                       : Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
      }
    }
  }

  // Step 10: geometry-wise filter of the visibility pool under the aux pose.
  step.Restart();
  const double theta_squared = po.geometry_filter_threshold_px * po.geometry_filter_threshold_px;
  scratch.match_indices.clear();
  for (uint32_t m : cascade.visibility_pool) {
    const Match& match = cascade.matches[m];
    if (SquaredReprojectionError(aux_pose, focal, scratch.centred_keypoints[match.query_index],
                                 LocalPoint(points, match.point_id)) < theta_squared) {
      scratch.match_indices.push_back(m);
    }
  }
  result.pose.num_geometry_filtered = scratch.match_indices.size();
  result.pose.geometry_filter_ms = step.ElapsedMs();
  if (scratch.match_indices.size() < std::max<size_t>(3, po.min_inliers)) {
    return fail("geometry filter: " + std::to_string(scratch.match_indices.size()) +
                " matches within " + std::to_string(po.geometry_filter_threshold_px) +
                " px of the auxiliary pose, need at least " + std::to_string(po.min_inliers));
  }

  // Step 11: final P3P RANSAC with focal f.
  step.Restart();
  gather(scratch.match_indices);
  RansacOptions final_ransac = aux_ransac;
  final_ransac.max_iterations = po.final_ransac_iterations;
  final_ransac.min_iterations = po.ransac_confidence >= 1.0 ? po.final_ransac_iterations : 0;
  final_ransac.num_hypotheses_to_keep = 0;
  CPFLOC_ASSIGN_OR_RETURN(AbsolutePoseResult final_pose,
                          EstimateAbsolutePose(scratch.points2d, scratch.points3d, focal,
                                               final_ransac, po.final_inlier_threshold_px));
  result.pose.final_iterations = final_pose.stats.iterations;
  result.pose.final_pose_ms = step.ElapsedMs();
  if (!final_pose.success) return fail("final pose: RANSAC found no pose with inliers");

  CameraPose cam_from_local = final_pose.cam_from_world;
  std::vector<size_t> inliers = std::move(final_pose.inlier_indices);
  if (po.refine_final_pose) {
    step.Restart();
    RefineAndReselectInliers(scratch.points2d, scratch.points3d, po, po.refine_focal && !camera,
                             &cam_from_local, &focal, &inliers);
    result.pose.refinement_ms = step.ElapsedMs();
  }
  result.pose.final_inliers = inliers.size();

  SetWorldPose(cam_from_local, points.origin, focal, &result);
  result.num_inliers = inliers.size();
  for (size_t i : inliers) {
    const Match& match = cascade.matches[scratch.match_indices[i]];
    result.inlier_query_indices.push_back(match.query_index);
    result.inlier_point_ids.push_back(match.point_id);
  }
  result.pose.total_ms = total.ElapsedMs();
  SetInlierVerdict(po.min_inliers, "final pose", &result);
  return result;
}

}  // namespace cpfloc
