#include "geometry/camera_model.h"

#include <cmath>
#include <sstream>

#include <Eigen/LU>

namespace cpfloc {
namespace {

struct ModelInfo {
  int id;
  const char* name;
  int num_params;
  const char* param_names;  // comma separated, for messages
  const char* kinds;        // per parameter: f focal, c principal point, k radial, p tangential
};

constexpr ModelInfo kModels[] = {
    {0, "SIMPLE_PINHOLE", 3, "f,cx,cy", "fcc"},
    {1, "PINHOLE", 4, "fx,fy,cx,cy", "ffcc"},
    {2, "SIMPLE_RADIAL", 4, "f,cx,cy,k", "fcck"},
    {3, "RADIAL", 5, "f,cx,cy,k1,k2", "fcckk"},
    {4, "OPENCV", 8, "fx,fy,cx,cy,k1,k2,p1,p2", "ffcckkpp"},
    {6, "FULL_OPENCV", 12, "fx,fy,cx,cy,k1,k2,p1,p2,k3,k4,k5,k6", "ffcckkppkkkk"},
};

const ModelInfo* FindModel(int id) {
  for (const ModelInfo& info : kModels) {
    if (info.id == id) return &info;
  }
  return nullptr;
}

std::string ParamName(const ModelInfo& info, size_t index) {
  std::stringstream names(info.param_names);
  std::string name;
  for (size_t i = 0; std::getline(names, name, ','); ++i) {
    if (i == index) return name;
  }
  return "param" + std::to_string(index);
}

bool IsSingleFocal(CameraModelId id) {
  return id == CameraModelId::kSimplePinhole || id == CameraModelId::kSimpleRadial ||
         id == CameraModelId::kRadial;
}

}  // namespace

std::string CameraModel::SupportedModelNames() {
  std::string names;
  for (const ModelInfo& info : kModels) names += (names.empty() ? "" : ", ") + std::string(info.name);
  return names;
}

std::string CameraModel::ModelName(int colmap_model_id) {
  const ModelInfo* info = FindModel(colmap_model_id);
  return info ? info->name : "";
}

int CameraModel::ModelIdFromName(const std::string& model_name) {
  for (const ModelInfo& info : kModels) {
    if (model_name == info.name) return info.id;
  }
  return -1;
}

int CameraModel::NumParams(int colmap_model_id) {
  const ModelInfo* info = FindModel(colmap_model_id);
  return info ? info->num_params : -1;
}

StatusOr<CameraModel> CameraModel::Create(const std::string& model_name, int width, int height,
                                          const std::vector<double>& params) {
  const int id = ModelIdFromName(model_name);
  if (id < 0) {
    return InvalidArgumentError("camera model name '" + model_name + "' is not one of " +
                                SupportedModelNames());
  }
  return Create(id, width, height, params);
}

StatusOr<CameraModel> CameraModel::Create(int colmap_model_id, int width, int height,
                                          const std::vector<double>& params) {
  const ModelInfo* info = FindModel(colmap_model_id);
  if (info == nullptr) {
    return InvalidArgumentError("camera model id " + std::to_string(colmap_model_id) +
                                " is not supported (supported: 0, 1, 2, 3, 4, 6)");
  }
  if (width <= 0 || height <= 0) {
    return InvalidArgumentError("camera " + std::string(info->name) + ": width " +
                                std::to_string(width) + " and height " + std::to_string(height) +
                                " must both be > 0");
  }
  if (static_cast<int>(params.size()) != info->num_params) {
    return InvalidArgumentError("camera " + std::string(info->name) + ": got " +
                                std::to_string(params.size()) + " params, expected " +
                                std::to_string(info->num_params) + " (" + info->param_names + ")");
  }
  for (size_t i = 0; i < params.size(); ++i) {
    if (!std::isfinite(params[i])) {
      return InvalidArgumentError("camera " + std::string(info->name) + ": param " +
                                  ParamName(*info, i) + " = " + std::to_string(params[i]) +
                                  " is not finite");
    }
    const char kind = info->kinds[i];
    const double limit = kind == 'k' ? kMaxRadialCoefficient : kind == 'p' ? kMaxTangentialCoefficient : 0.0;
    if (limit > 0.0 && std::abs(params[i]) > limit) {
      std::ostringstream message;
      message << "camera " << info->name << ": distortion " << ParamName(*info, i) << " = " << params[i]
              << " is outside [-" << limit << ", " << limit << "]";
      return InvalidArgumentError(message.str());
    }
  }
  CameraModel camera;
  camera.model_id_ = static_cast<CameraModelId>(colmap_model_id);
  camera.width_ = width;
  camera.height_ = height;
  camera.params_ = params;
  const int num_focals = IsSingleFocal(camera.model_id_) ? 1 : 2;
  for (int i = 0; i < num_focals; ++i) {
    if (!(params[i] > 0.0)) {
      return InvalidArgumentError("camera " + std::string(info->name) + ": focal " +
                                  ParamName(*info, i) + " = " + std::to_string(params[i]) +
                                  " must be > 0");
    }
  }
  const double cx = params[num_focals];
  const double cy = params[num_focals + 1];
  if (cx < 0.0 || cx > width) {
    return InvalidArgumentError("camera " + std::string(info->name) + ": principal point cx = " +
                                std::to_string(cx) + " outside [0, width = " +
                                std::to_string(width) + "]");
  }
  if (cy < 0.0 || cy > height) {
    return InvalidArgumentError("camera " + std::string(info->name) + ": principal point cy = " +
                                std::to_string(cy) + " outside [0, height = " +
                                std::to_string(height) + "]");
  }
  return camera;
}

double CameraModel::focal_x() const { return params_[0]; }
double CameraModel::focal_y() const { return IsSingleFocal(model_id_) ? params_[0] : params_[1]; }

Eigen::Vector2d CameraModel::principal_point() const {
  const int offset = IsSingleFocal(model_id_) ? 1 : 2;
  return {params_[offset], params_[offset + 1]};
}

bool CameraModel::has_distortion() const {
  return model_id_ != CameraModelId::kSimplePinhole && model_id_ != CameraModelId::kPinhole;
}

Eigen::Vector2d CameraModel::Distort(const Eigen::Vector2d& p) const {
  const double x = p.x(), y = p.y();
  const double r2 = x * x + y * y;
  const std::vector<double>& k = params_;
  switch (model_id_) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kPinhole:
      return p;
    case CameraModelId::kSimpleRadial:
      return p * (1.0 + k[3] * r2);
    case CameraModelId::kRadial:
      return p * (1.0 + k[3] * r2 + k[4] * r2 * r2);
    case CameraModelId::kOpenCv: {
      const double radial = 1.0 + k[4] * r2 + k[5] * r2 * r2;
      const double p1 = k[6], p2 = k[7];
      return {x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
              y * radial + 2.0 * p2 * x * y + p1 * (r2 + 2.0 * y * y)};
    }
    case CameraModelId::kFullOpenCv: {
      const double r4 = r2 * r2, r6 = r4 * r2;
      const double radial = (1.0 + k[4] * r2 + k[5] * r4 + k[8] * r6) /
                            (1.0 + k[9] * r2 + k[10] * r4 + k[11] * r6);
      const double p1 = k[6], p2 = k[7];
      return {x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
              y * radial + 2.0 * p2 * x * y + p1 * (r2 + 2.0 * y * y)};
    }
  }
  return p;
}

Eigen::Vector2d CameraModel::DistortWithJacobian(const Eigen::Vector2d& p, Eigen::Matrix2d* jacobian) const {
  const double x = p.x(), y = p.y();
  const double r2 = x * x + y * y;
  const std::vector<double>& k = params_;
  // Radial models: p * s(r^2), whose Jacobian is s I + 2 s'(r^2) p p^T; the tangential terms
  // of the OpenCV models add their own.
  double s = 1.0, ds = 0.0;  // s(r^2) and ds / d(r^2)
  double p1 = 0.0, p2 = 0.0;
  switch (model_id_) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kPinhole:
      break;
    case CameraModelId::kSimpleRadial:
      s = 1.0 + k[3] * r2;
      ds = k[3];
      break;
    case CameraModelId::kRadial:
      s = 1.0 + k[3] * r2 + k[4] * r2 * r2;
      ds = k[3] + 2.0 * k[4] * r2;
      break;
    case CameraModelId::kOpenCv:
      s = 1.0 + k[4] * r2 + k[5] * r2 * r2;
      ds = k[4] + 2.0 * k[5] * r2;
      p1 = k[6];
      p2 = k[7];
      break;
    case CameraModelId::kFullOpenCv: {
      const double r4 = r2 * r2, r6 = r4 * r2;
      const double numerator = 1.0 + k[4] * r2 + k[5] * r4 + k[8] * r6;
      const double denominator = 1.0 + k[9] * r2 + k[10] * r4 + k[11] * r6;
      const double d_numerator = k[4] + 2.0 * k[5] * r2 + 3.0 * k[8] * r4;
      const double d_denominator = k[9] + 2.0 * k[10] * r2 + 3.0 * k[11] * r4;
      s = numerator / denominator;
      ds = (d_numerator * denominator - numerator * d_denominator) / (denominator * denominator);
      p1 = k[6];
      p2 = k[7];
      break;
    }
  }
  *jacobian << s + 2.0 * ds * x * x, 2.0 * ds * x * y,
               2.0 * ds * x * y, s + 2.0 * ds * y * y;
  if (p1 == 0.0 && p2 == 0.0) return p * s;
  (*jacobian)(0, 0) += 2.0 * p1 * y + 6.0 * p2 * x;
  (*jacobian)(0, 1) += 2.0 * p1 * x + 2.0 * p2 * y;
  (*jacobian)(1, 0) += 2.0 * p2 * y + 2.0 * p1 * x;
  (*jacobian)(1, 1) += 2.0 * p2 * x + 6.0 * p1 * y;
  return {x * s + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
          y * s + 2.0 * p2 * x * y + p1 * (r2 + 2.0 * y * y)};
}

Eigen::Vector2d CameraModel::NormalizedToImage(const Eigen::Vector2d& normalized) const {
  const Eigen::Vector2d distorted = Distort(normalized);
  const Eigen::Vector2d pp = principal_point();
  return {focal_x() * distorted.x() + pp.x(), focal_y() * distorted.y() + pp.y()};
}

std::optional<Eigen::Vector2d> CameraModel::ImageToNormalized(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d pp = principal_point();
  const Eigen::Vector2d distorted((pixel.x() - pp.x()) / focal_x(),
                                  (pixel.y() - pp.y()) / focal_y());
  if (!has_distortion()) return distorted;
  // Newton on Distort(u) = distorted with the analytic Jacobian, starting at the distorted point
  // (distortion is a small perturbation of identity in realistic cameras).
  Eigen::Vector2d u = distorted;
  Eigen::Matrix2d jacobian;
  constexpr int kMaxIterations = 100;
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    const Eigen::Vector2d residual = DistortWithJacobian(u, &jacobian) - distorted;
    if (residual.squaredNorm() < 1e-28) break;
    const double det = jacobian.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-12) break;
    const Eigen::Vector2d delta = jacobian.inverse() * residual;
    u -= delta;
    if (!u.allFinite()) return std::nullopt;
    if (delta.squaredNorm() < 1e-30 * std::max(1.0, u.squaredNorm())) break;
  }
  // Converged (1e-10 in normalized units is ~1e-7 px), and on the side of the distortion that
  // a lens has: orientation kept and not turned around (Jacobian with positive determinant and
  // trace, the point on the same side of the centre). A pixel beyond the fold of a
  // non-monotonic distortion only has such mirrored preimages, and no meaningful position.
  const Eigen::Vector2d residual = DistortWithJacobian(u, &jacobian) - distorted;
  if (!u.allFinite() || !(residual.squaredNorm() <= 1e-20 * std::max(1.0, distorted.squaredNorm()))) {
    return std::nullopt;
  }
  if (!(jacobian.determinant() > 0.0) || !(jacobian.trace() > 0.0) || u.dot(distorted) < 0.0) {
    return std::nullopt;
  }
  return u;
}

}  // namespace cpfloc
