#include "baseline/full_descriptor_localizer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "geometry/absolute_pose_estimators.h"
#include "geometry/camera_model.h"
#include "pipeline/final_pose.h"
#include "pipeline/pose_finalization.h"
#include "util/descriptor.h"
#include "util/timer.h"

namespace cpfloc {
namespace {

uint32_t SquaredDistance(const uint8_t* a, const uint8_t* b) {
  uint32_t sum = 0;
  for (int k = 0; k < kDescriptorDim; ++k) {
    const int d = static_cast<int>(a[k]) - static_cast<int>(b[k]);
    sum += static_cast<uint32_t>(d * d);
  }
  return sum;
}

}  // namespace

Status FullDescriptorOptions::Validate() const {
  if (!(ratio > 0.0 && ratio <= 1.0)) {
    return InvalidArgumentError("FullDescriptorOptions.ratio = " + std::to_string(ratio) +
                                " must be in (0, 1]");
  }
  return localizer.Validate();
}

StatusOr<std::unique_ptr<FullDescriptorLocalizer>> FullDescriptorLocalizer::Create(
    std::shared_ptr<const FullDescriptorModel> model, const FullDescriptorOptions& options) {
  if (model == nullptr) return InvalidArgumentError("FullDescriptorLocalizer needs a model");
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  QuantizerOptions quantizer_options;
  quantizer_options.coarse_probes = options.localizer.coarse_probes;
  CPFLOC_ASSIGN_OR_RETURN(Quantizer quantizer, Quantizer::Create(model->vocabulary(), quantizer_options));
  return std::unique_ptr<FullDescriptorLocalizer>(
      new FullDescriptorLocalizer(std::move(model), options, std::move(quantizer)));
}

StatusOr<LocalizationResult> FullDescriptorLocalizer::Localize(const QueryView& query) const {
  Timer total;
  const LocalizerOptions& lo = options_.localizer;
  const PoseStageOptions& po = lo.pose;
  CPFLOC_RETURN_IF_ERROR(ValidateQuery(query, lo.max_features, lo.max_image_dimension));
  std::optional<CameraModel> camera;
  if (query.intrinsics != nullptr && lo.focal_mode != FocalMode::kUnknown) {
    auto created = CameraModel::Create(query.intrinsics->colmap_model_id,
                                       static_cast<int>(query.image_width),
                                       static_cast<int>(query.image_height), query.intrinsics->params);
    if (!created.ok()) return created.status().WithContext("intrinsics");
    camera = std::move(created).value();
  } else if (lo.focal_mode == FocalMode::kKnown) {
    return InvalidArgumentError("focal mode is 'known' but the query carries no intrinsics");
  }

  LocalizationResult result;
  const size_t n = query.num_features();
  Timer step;
  std::vector<uint32_t> words(n);
  QuantizerScratch scratch;
  CPFLOC_RETURN_IF_ERROR(quantizer_.AssignBatch(query.descriptors, n, words, &scratch));
  result.pose.quantization_ms = step.ElapsedMs();

  // Nearest and second-nearest entry within the word; ratio test on L2 distances (squared).
  step.Restart();
  const FullDescriptorModel& m = *model_;
  const double squared_ratio = options_.ratio * options_.ratio;
  std::vector<uint32_t> match_query, match_point;
  size_t num_candidates = 0;
  for (size_t i = 0; i < n; ++i) {
    const uint32_t word = words[i];
    const uint32_t begin = m.word_entry_offsets[word], end = m.word_entry_offsets[word + 1];
    if (begin == end) continue;
    if (IsZeroDescriptor(query.descriptors.data() + i * kDescriptorDim)) {
      ++result.cascade.num_zero_descriptors;  // no descriptor: matches nothing, as in CPF
      continue;
    }
    ++num_candidates;
    if (end - begin < 2) continue;
    const uint8_t* d = query.descriptors.data() + i * kDescriptorDim;
    uint32_t best = std::numeric_limits<uint32_t>::max(), second = best, best_entry = begin;
    for (uint32_t e = begin; e < end; ++e) {
      const uint32_t distance =
          SquaredDistance(d, m.entry_descriptors.data() + static_cast<size_t>(e) * kDescriptorDim);
      if (distance < best) {
        second = best;
        best = distance;
        best_entry = e;
      } else if (distance < second) {
        second = distance;
      }
    }
    if (static_cast<double>(best) < squared_ratio * static_cast<double>(second)) {
      match_query.push_back(static_cast<uint32_t>(i));
      match_point.push_back(m.entry_point_ids[best_entry]);
    }
  }
  result.cascade.num_query_descriptors = n;
  result.cascade.num_matches = num_candidates;
  result.cascade.num_ratio_test_passed = match_query.size();
  result.cascade.matching_ms = step.ElapsedMs();

  // Centred keypoints (undistorted with known intrinsics), as the cascade's pose stages do.
  double focal = 0.0;
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  Eigen::Vector2d centre(0.5 * query.image_width, 0.5 * query.image_height);
  if (!camera && query.intrinsics != nullptr &&
      lo.principal_point == UnknownFocalPrincipalPoint::kFromIntrinsics) {
    auto intrinsics = CameraModel::Create(query.intrinsics->colmap_model_id,
                                          static_cast<int>(query.image_width),
                                          static_cast<int>(query.image_height), query.intrinsics->params);
    if (!intrinsics.ok()) return intrinsics.status().WithContext("intrinsics");
    centre = intrinsics->principal_point();
  }
  if (camera) focal = camera->mean_focal();
  size_t kept = 0;  // matches whose keypoint undistorts (the others are dropped)
  for (size_t k = 0; k < match_query.size(); ++k) {
    const uint32_t i = match_query[k];
    const Eigen::Vector2d pixel(query.keypoints_xy[2 * i], query.keypoints_xy[2 * i + 1]);
    std::optional<Eigen::Vector2d> centred = Eigen::Vector2d(pixel - centre);
    if (camera) {
      centred = camera->ImageToNormalized(pixel);
      if (!centred) continue;
      *centred *= focal;
    }
    points2d.push_back(*centred);
    const float* p = m.point_offsets_xyz.data() + 3ull * match_point[k];
    points3d.emplace_back(p[0], p[1], p[2]);
    match_query[kept] = match_query[k];
    match_point[kept] = match_point[k];
    ++kept;
  }
  match_query.resize(kept);
  match_point.resize(kept);
  result.pose.focal_known = camera.has_value();
  auto fail = [&](std::string reason) { return Failed(std::move(reason), total.ElapsedMs(), &result); };
  const size_t sample = camera ? 3 : 4;
  if (points2d.size() < std::max(sample, static_cast<size_t>(po.min_inliers))) {
    return fail("ratio test: " + std::to_string(points2d.size()) + " matches, need at least " +
                std::to_string(std::max(sample, static_cast<size_t>(po.min_inliers))));
  }

  step.Restart();
  const RansacOptions ransac = FinalRansacOptions(po);
  StatusOr<AbsolutePoseResult> estimated = Status(StatusCode::kUnknown, "not run");
  if (camera) {
    estimated = EstimateAbsolutePose(points2d, points3d, focal, ransac, po.final_inlier_threshold_px);
  } else {
    const double max_dimension = std::max(query.image_width, query.image_height);
    P4PfOptions p4pf;
    p4pf.min_focal = po.min_focal_factor * max_dimension;
    p4pf.max_focal = po.max_focal_factor * max_dimension;
    estimated = EstimateAbsolutePoseUnknownFocal(points2d, points3d, p4pf, ransac,
                                                 po.final_inlier_threshold_px);
  }
  if (!estimated.ok()) return estimated.status();
  result.pose.final_iterations = estimated->stats.iterations;
  result.pose.final_pose_ms = step.ElapsedMs();
  if (!estimated->success) return fail("pose: RANSAC found no pose with inliers");
  if (!camera) focal = estimated->focal;

  FinalPose pose;
  pose.success = true;
  pose.cam_from_local = estimated->cam_from_world;
  pose.focal = focal;
  pose.inliers = estimated->inlier_indices;
  if (po.refine_final_pose) {
    step.Restart();
    CPFLOC_ASSIGN_OR_RETURN(
        const RefinementResult refinement,
        RefineFinalPose(points2d, points3d, po.refine_focal && !camera,
                        std::max(query.image_width, query.image_height), po, &pose));
    result.pose.refined = refinement.kept;
    result.pose.refinement_rejection = refinement.rejection;
    result.pose.refinement_ms = step.ElapsedMs();
  }
  result.pose.final_inliers = pose.inliers.size();
  result.pose.principal_focal_length = pose.focal;

  SetWorldPose(pose.cam_from_local, m.origin.data(), pose.focal, &result);
  SetPoseUncertainty(pose.uncertainty, &result);
  result.num_inliers = pose.inliers.size();
  for (size_t i : pose.inliers) {
    result.inlier_query_indices.push_back(match_query[i]);
    result.inlier_point_ids.push_back(match_point[i]);
  }
  result.pose.total_ms = total.ElapsedMs();
  SetInlierVerdict(po.min_inliers, "pose", &result);
  return result;
}

}  // namespace cpfloc
