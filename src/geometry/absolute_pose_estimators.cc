#include "geometry/absolute_pose_estimators.h"

#include <cmath>
#include <limits>
#include <string>

#include "geometry/solvers/p3p.h"

namespace cpfloc {
namespace {

// LO step: a few robust Gauss-Newton iterations on the current inliers.
PoseRefinementOptions LocalOptimizationOptions(double squared_threshold, bool refine_focal) {
  PoseRefinementOptions options;
  options.max_iterations = 5;
  options.loss = RobustLoss::kCauchy;
  options.loss_scale = std::sqrt(squared_threshold);
  options.refine_focal = refine_focal;
  return options;
}

Status ValidateInputs(std::span<const Eigen::Vector2d> points2d,
                      std::span<const Eigen::Vector3d> points3d, const RansacOptions& options,
                      double pixel_threshold, std::span<const uint32_t> sample_groups) {
  if (points2d.size() != points3d.size()) {
    return InvalidArgumentError("points2d has " + std::to_string(points2d.size()) +
                                " entries but points3d has " + std::to_string(points3d.size()));
  }
  if (!sample_groups.empty() && sample_groups.size() != points2d.size()) {
    return InvalidArgumentError("sample_groups has " + std::to_string(sample_groups.size()) +
                                " entries but points2d has " + std::to_string(points2d.size()));
  }
  if (!(pixel_threshold > 0.0) || !std::isfinite(pixel_threshold)) {
    return InvalidArgumentError("pixel_threshold = " + std::to_string(pixel_threshold) +
                                " must be finite and > 0");
  }
  return options.Validate();
}

// A hypothesis the pose prior rules out: no inliers, never the best.
double Inadmissible(size_t* num_inliers) {
  *num_inliers = 0;
  return std::numeric_limits<double>::infinity();
}

// MSAC: inliers contribute their squared error, outliers the squared threshold.
double MsacScore(const CameraPose& pose, double focal, std::span<const Eigen::Vector2d> points2d,
                 std::span<const Eigen::Vector3d> points3d, double squared_threshold,
                 size_t* num_inliers) {
  double score = 0.0;
  size_t inliers = 0;
  for (size_t i = 0; i < points2d.size(); ++i) {
    const double e = SquaredReprojectionError(pose, focal, points2d[i], points3d[i]);
    if (e < squared_threshold) {
      ++inliers;
      score += e;
    } else {
      score += squared_threshold;
    }
  }
  *num_inliers = inliers;
  return score;
}

void ReprojectionInlierMask(const CameraPose& pose, double focal,
                            std::span<const Eigen::Vector2d> points2d,
                            std::span<const Eigen::Vector3d> points3d, double squared_threshold,
                            std::vector<char>* mask) {
  mask->assign(points2d.size(), 0);
  for (size_t i = 0; i < points2d.size(); ++i) {
    (*mask)[i] = SquaredReprojectionError(pose, focal, points2d[i], points3d[i]) < squared_threshold;
  }
}

// Pose-with-focal models (P4Pf, the focal grid): a constraint check, then MSAC at the model's f.
double ScorePoseWithFocal(const PoseWithFocal& model, std::span<const Eigen::Vector2d> points2d,
                          std::span<const Eigen::Vector3d> points3d, double squared_threshold,
                          const PoseConstraint* constraint, size_t* num_inliers) {
  if (constraint != nullptr && !constraint->Admits(model.cam_from_world)) {
    return Inadmissible(num_inliers);
  }
  return MsacScore(model.cam_from_world, model.focal, points2d, points3d, squared_threshold,
                   num_inliers);
}

// LO for pose-with-focal models: pose and f refined on the inliers when there are more than
// `min_inliers`; kept only with f in [min_focal, max_focal].
void RefinePoseWithFocal(std::span<const Eigen::Vector2d> points2d,
                         std::span<const Eigen::Vector3d> points3d, double squared_threshold,
                         size_t min_inliers, double min_focal, double max_focal,
                         std::vector<size_t>* scratch_inliers, PoseWithFocal* model) {
  scratch_inliers->clear();
  for (size_t i = 0; i < points2d.size(); ++i) {
    if (SquaredReprojectionError(model->cam_from_world, model->focal, points2d[i], points3d[i]) <
        squared_threshold) {
      scratch_inliers->push_back(i);
    }
  }
  if (scratch_inliers->size() <= min_inliers) return;
  PoseWithFocal refined = *model;
  RefinePose(points2d, points3d, *scratch_inliers, LocalOptimizationOptions(squared_threshold, true),
             &refined.cam_from_world, &refined.focal);
  if (refined.focal >= min_focal && refined.focal <= max_focal) *model = refined;
}


// RANSAC's answer over pose-with-focal models as the entry points return it.
AbsolutePoseResult PoseWithFocalResult(RansacResult<PoseWithFocal>&& ransac) {
  AbsolutePoseResult result;
  result.success = ransac.success;
  result.cam_from_world = ransac.model.cam_from_world;
  result.focal = ransac.model.focal;
  result.num_inliers = ransac.stats.num_inliers;
  result.inlier_indices = ransac.stats.inlier_indices;
  result.inlier_mask = ransac.stats.inlier_mask;
  for (const auto& h : ransac.hypotheses) {
    result.hypotheses.push_back({h.model.cam_from_world, h.model.focal, h.num_inliers, h.score});
  }
  result.stats = std::move(ransac.stats);
  return result;
}

}  // namespace

double SquaredReprojectionError(const CameraPose& cam_from_world, double focal,
                                const Eigen::Vector2d& point2d, const Eigen::Vector3d& point3d) {
  const Eigen::Vector3d cam = cam_from_world.Transform(point3d);
  if (!(cam.z() > 0.0)) return std::numeric_limits<double>::infinity();
  const double e = (focal * cam.head<2>() / cam.z() - point2d).squaredNorm();
  return std::isfinite(e) ? e : std::numeric_limits<double>::infinity();
}

// ---- known focal ----------------------------------------------------------------------------

CorrespondenceEstimatorBase::CorrespondenceEstimatorBase(
    std::span<const Eigen::Vector2d> points2d, std::span<const Eigen::Vector3d> points3d,
    double pixel_threshold, std::span<const uint32_t> sample_groups,
    const PoseConstraint* constraint)
    : points2d_(points2d),
      points3d_(points3d),
      sample_groups_(sample_groups),
      constraint_(constraint),
      squared_threshold_(pixel_threshold * pixel_threshold) {
  scratch_inliers_.reserve(points2d.size());
}

double PoseWithFocalEstimatorBase::ScoreModel(const Model& model, size_t* num_inliers) const {
  return ScorePoseWithFocal(model, points2d_, points3d_, squared_threshold_, constraint_, num_inliers);
}

void PoseWithFocalEstimatorBase::InlierMask(const Model& model, std::vector<char>* mask) const {
  ReprojectionInlierMask(model.cam_from_world, model.focal, points2d_, points3d_,
                         squared_threshold_, mask);
}

KnownFocalPoseEstimator::KnownFocalPoseEstimator(std::span<const Eigen::Vector2d> points2d,
                                                 std::span<const Eigen::Vector3d> points3d,
                                                 double focal, double pixel_threshold,
                                                 std::span<const uint32_t> sample_groups,
                                                 const PoseConstraint* constraint)
    : CorrespondenceEstimatorBase(points2d, points3d, pixel_threshold, sample_groups, constraint),
      focal_(focal) {
  bearings_.reserve(points2d.size());
  for (const Eigen::Vector2d& p : points2d) {
    bearings_.push_back(Eigen::Vector3d(p.x() / focal, p.y() / focal, 1.0).normalized());
  }
}

int KnownFocalPoseEstimator::GenerateModels(const size_t* sample, std::vector<Model>* models) const {
  const Eigen::Vector3d bearings[3] = {bearings_[sample[0]], bearings_[sample[1]], bearings_[sample[2]]};
  const Eigen::Vector3d points[3] = {points3d_[sample[0]], points3d_[sample[1]], points3d_[sample[2]]};
  return SolveP3P(bearings, points, models);
}

double KnownFocalPoseEstimator::ScoreModel(const Model& model, size_t* num_inliers) const {
  if (constraint_ != nullptr && !constraint_->Admits(model)) return Inadmissible(num_inliers);
  return MsacScore(model, focal_, points2d_, points3d_, squared_threshold_, num_inliers);
}

void KnownFocalPoseEstimator::InlierMask(const Model& model, std::vector<char>* mask) const {
  ReprojectionInlierMask(model, focal_, points2d_, points3d_, squared_threshold_, mask);
}

void KnownFocalPoseEstimator::Refine(Model* model) const {
  scratch_inliers_.clear();
  for (size_t i = 0; i < points2d_.size(); ++i) {
    if (SquaredReprojectionError(*model, focal_, points2d_[i], points3d_[i]) < squared_threshold_) {
      scratch_inliers_.push_back(i);
    }
  }
  if (scratch_inliers_.size() <= static_cast<size_t>(kSampleSize)) return;
  double focal = focal_;
  RefinePose(points2d_, points3d_, scratch_inliers_, LocalOptimizationOptions(squared_threshold_, false),
             model, &focal);
}

// ---- unknown focal --------------------------------------------------------------------------

UnknownFocalPoseEstimator::UnknownFocalPoseEstimator(std::span<const Eigen::Vector2d> points2d,
                                                     std::span<const Eigen::Vector3d> points3d,
                                                     const P4PfOptions& p4pf_options,
                                                     double pixel_threshold,
                                                     std::span<const uint32_t> sample_groups,
                                                     const PoseConstraint* constraint)
    : PoseWithFocalEstimatorBase(points2d, points3d, pixel_threshold, sample_groups, constraint),
      p4pf_options_(p4pf_options) {
  scratch_poses_.reserve(8);
  scratch_focals_.reserve(8);
}

int UnknownFocalPoseEstimator::GenerateModels(const size_t* sample, std::vector<Model>* models) const {
  const Eigen::Vector2d x[4] = {points2d_[sample[0]], points2d_[sample[1]], points2d_[sample[2]],
                                points2d_[sample[3]]};
  const Eigen::Vector3d X[4] = {points3d_[sample[0]], points3d_[sample[1]], points3d_[sample[2]],
                                points3d_[sample[3]]};
  models->clear();
  const int n = SolveP4Pf(x, X, p4pf_options_, &scratch_poses_, &scratch_focals_);
  for (int s = 0; s < n; ++s) models->push_back({scratch_poses_[s], scratch_focals_[s]});
  return n;
}

void UnknownFocalPoseEstimator::Refine(Model* model) const {
  RefinePoseWithFocal(points2d_, points3d_, squared_threshold_, kSampleSize, p4pf_options_.min_focal,
                      p4pf_options_.max_focal, &scratch_inliers_, model);
}

// ---- unknown focal, P3P over a focal grid ---------------------------------------------------

std::vector<double> GeometricFocalGrid(double min_focal, double max_focal, double step) {
  std::vector<double> focals;
  if (!(min_focal > 0.0) || !(max_focal >= min_focal) || !(step > 1.0)) return focals;
  const size_t count =
      1 + static_cast<size_t>(std::ceil(std::log(max_focal / min_focal) / std::log(step) - 1e-9));
  for (size_t i = 0; i < count; ++i) {
    // Evenly spaced in log f, both ends exact.
    const double t = count == 1 ? 0.0 : static_cast<double>(i) / static_cast<double>(count - 1);
    focals.push_back(min_focal * std::pow(max_focal / min_focal, t));
  }
  return focals;
}

FocalGridPoseEstimator::FocalGridPoseEstimator(std::span<const Eigen::Vector2d> points2d,
                                               std::span<const Eigen::Vector3d> points3d,
                                               std::span<const double> focals,
                                               double pixel_threshold,
                                               std::span<const uint32_t> sample_groups,
                                               const PoseConstraint* constraint)
    : PoseWithFocalEstimatorBase(points2d, points3d, pixel_threshold, sample_groups, constraint),
      focals_(focals) {
  scratch_poses_.reserve(4);
}

int FocalGridPoseEstimator::GenerateModels(const size_t* sample, std::vector<Model>* models) const {
  const Eigen::Vector3d points[3] = {points3d_[sample[0]], points3d_[sample[1]], points3d_[sample[2]]};
  models->clear();
  for (const double focal : focals_) {
    Eigen::Vector3d bearings[3];
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d& p = points2d_[sample[k]];
      bearings[k] = Eigen::Vector3d(p.x() / focal, p.y() / focal, 1.0).normalized();
    }
    const int n = SolveP3P(bearings, points, &scratch_poses_);
    for (int s = 0; s < n; ++s) models->push_back({scratch_poses_[s], focal});
  }
  return static_cast<int>(models->size());
}

void FocalGridPoseEstimator::Refine(Model* model) const {
  // f joins the pose only with a point beyond the 4 a pose and a focal need.
  RefinePoseWithFocal(points2d_, points3d_, squared_threshold_, 4, focals_.front(), focals_.back(),
                      &scratch_inliers_, model);
}

// ---- entry points ---------------------------------------------------------------------------

StatusOr<AbsolutePoseResult> EstimateAbsolutePose(std::span<const Eigen::Vector2d> points2d,
                                                  std::span<const Eigen::Vector3d> points3d,
                                                  double focal, const RansacOptions& ransac_options,
                                                  double pixel_threshold,
                                                  std::span<const uint32_t> sample_groups,
                                                  const PoseConstraint* constraint) {
  CPFLOC_RETURN_IF_ERROR(
      ValidateInputs(points2d, points3d, ransac_options, pixel_threshold, sample_groups));
  if (!(focal > 0.0) || !std::isfinite(focal)) {
    return InvalidArgumentError("focal = " + std::to_string(focal) + " must be finite and > 0");
  }
  const KnownFocalPoseEstimator estimator(points2d, points3d, focal, pixel_threshold,
                                          sample_groups, constraint);
  RansacResult<CameraPose> ransac = Ransac(estimator, ransac_options);
  AbsolutePoseResult result;
  result.success = ransac.success;
  result.cam_from_world = ransac.model;
  result.focal = focal;
  result.num_inliers = ransac.stats.num_inliers;
  result.inlier_indices = ransac.stats.inlier_indices;
  result.inlier_mask = ransac.stats.inlier_mask;
  for (const auto& h : ransac.hypotheses) result.hypotheses.push_back({h.model, focal, h.num_inliers, h.score});
  result.stats = std::move(ransac.stats);
  return result;
}

StatusOr<AbsolutePoseResult> EstimateAbsolutePoseUnknownFocal(
    std::span<const Eigen::Vector2d> points2d, std::span<const Eigen::Vector3d> points3d,
    const P4PfOptions& p4pf_options, const RansacOptions& ransac_options, double pixel_threshold,
    std::span<const uint32_t> sample_groups, const PoseConstraint* constraint) {
  CPFLOC_RETURN_IF_ERROR(
      ValidateInputs(points2d, points3d, ransac_options, pixel_threshold, sample_groups));
  CPFLOC_RETURN_IF_ERROR(p4pf_options.Validate());
  const UnknownFocalPoseEstimator estimator(points2d, points3d, p4pf_options, pixel_threshold,
                                            sample_groups, constraint);
  return PoseWithFocalResult(Ransac(estimator, ransac_options));
}

StatusOr<AbsolutePoseResult> EstimateAbsolutePoseFocalGrid(
    std::span<const Eigen::Vector2d> points2d, std::span<const Eigen::Vector3d> points3d,
    std::span<const double> focals,
    const RansacOptions& ransac_options, double pixel_threshold,
    std::span<const uint32_t> sample_groups, const PoseConstraint* constraint) {
  CPFLOC_RETURN_IF_ERROR(
      ValidateInputs(points2d, points3d, ransac_options, pixel_threshold, sample_groups));
  if (focals.empty()) return InvalidArgumentError("focal grid is empty (need at least one focal)");
  for (size_t i = 0; i < focals.size(); ++i) {
    if (!(focals[i] > 0.0) || !std::isfinite(focals[i]) || (i > 0 && !(focals[i] > focals[i - 1]))) {
      return InvalidArgumentError("focal grid[" + std::to_string(i) + "] = " +
                                  std::to_string(focals[i]) + " must be finite, > 0 and ascending");
    }
  }
  const FocalGridPoseEstimator estimator(points2d, points3d, focals, pixel_threshold, sample_groups,
                                         constraint);
  return PoseWithFocalResult(Ransac(estimator, ransac_options));
}

}  // namespace cpfloc
