#include "geometry/camera_model.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace cpfloc {
namespace {

struct ModelCase {
  const char* name;
  std::vector<double> params;
};

std::vector<ModelCase> RealisticModels() {
  return {
      {"SIMPLE_PINHOLE", {1000.0, 640.0, 480.0}},
      {"PINHOLE", {1000.0, 1010.0, 640.0, 470.0}},
      {"SIMPLE_RADIAL", {1000.0, 640.0, 480.0, -0.12}},
      {"RADIAL", {1000.0, 640.0, 480.0, -0.15, 0.03}},
      {"OPENCV", {1000.0, 1005.0, 645.0, 475.0, -0.2, 0.05, 0.001, -0.0015}},
      {"FULL_OPENCV", {1000.0, 1005.0, 645.0, 475.0, -0.2, 0.05, 0.001, -0.0015, 0.01, 0.02, 0.001, 0.0005}},
  };
}

TEST(CameraModelTest, RoundTripsPixelsThroughNormalizedCoordinates) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1280.0), v(0.0, 960.0);
  for (const ModelCase& model : RealisticModels()) {
    const StatusOr<CameraModel> camera = CameraModel::Create(model.name, 1280, 960, model.params);
    ASSERT_TRUE(camera.ok()) << camera.status().ToString();
    EXPECT_EQ(camera->model_name(), model.name);
    double worst = 0.0;
    for (int i = 0; i < 2000; ++i) {
      const Eigen::Vector2d pixel(u(rng), v(rng));
      const Eigen::Vector2d back = camera->NormalizedToImage(camera->ImageToNormalized(pixel).value());
      worst = std::max(worst, (back - pixel).norm());
    }
    EXPECT_LT(worst, 1e-6) << model.name;
  }
}

TEST(CameraModelTest, UndistortionInvertsDistortionInNormalizedCoordinates) {
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> n(-0.6, 0.6);
  for (const ModelCase& model : RealisticModels()) {
    const CameraModel camera = *CameraModel::Create(model.name, 1280, 960, model.params);
    for (int i = 0; i < 1000; ++i) {
      const Eigen::Vector2d normalized(n(rng), n(rng));
      const Eigen::Vector2d pixel = camera.NormalizedToImage(normalized);
      EXPECT_LT((camera.ImageToNormalized(pixel).value() - normalized).norm(), 1e-9) << model.name;
    }
  }
}

// The undistortion's Newton step uses DistortWithJacobian: its value is Distort's, its Jacobian
// the central difference of Distort (to the difference's own error) for every model.
TEST(CameraModelTest, AnalyticDistortionJacobianMatchesCentralDifferences) {
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> n(-0.7, 0.7);
  for (const ModelCase& model : RealisticModels()) {
    const CameraModel camera = *CameraModel::Create(model.name, 1280, 960, model.params);
    double worst_value = 0.0, worst_jacobian = 0.0;
    for (int i = 0; i < 500; ++i) {
      const Eigen::Vector2d p(n(rng), n(rng));
      Eigen::Matrix2d jacobian;
      const Eigen::Vector2d value = camera.DistortWithJacobian(p, &jacobian);
      worst_value = std::max(worst_value, (value - camera.Distort(p)).norm());
      Eigen::Matrix2d numeric;
      constexpr double h = 1e-6;
      for (int c = 0; c < 2; ++c) {
        Eigen::Vector2d step = Eigen::Vector2d::Zero();
        step[c] = h;
        numeric.col(c) = (camera.Distort(p + step) - camera.Distort(p - step)) / (2 * h);
      }
      worst_jacobian = std::max(worst_jacobian, (jacobian - numeric).cwiseAbs().maxCoeff());
    }
    EXPECT_LT(worst_value, 1e-15) << model.name;
    EXPECT_LT(worst_jacobian, 1e-8) << model.name;
    if (!camera.has_distortion()) {
      Eigen::Matrix2d jacobian;
      camera.DistortWithJacobian(Eigen::Vector2d(0.3, -0.2), &jacobian);
      EXPECT_TRUE(jacobian.isIdentity()) << model.name;
    }
  }
}

TEST(CameraModelTest, PinholeFollowsColmapPixelConvention) {
  const CameraModel camera = *CameraModel::Create(1, 640, 480, {500.0, 400.0, 320.0, 240.0});
  // The principal point maps to the optical axis; one focal length right is x = 1.
  EXPECT_LT(camera.ImageToNormalized({320.0, 240.0}).value().norm(), 1e-15);
  EXPECT_LT((camera.ImageToNormalized({820.0, 640.0}).value() - Eigen::Vector2d(1.0, 1.0)).norm(), 1e-15);
  EXPECT_DOUBLE_EQ(camera.focal_x(), 500.0);
  EXPECT_DOUBLE_EQ(camera.focal_y(), 400.0);
  EXPECT_FALSE(camera.has_distortion());
}

TEST(CameraModelTest, NamesAndIdsAgreeWithColmap) {
  EXPECT_EQ(CameraModel::ModelIdFromName("SIMPLE_PINHOLE"), 0);
  EXPECT_EQ(CameraModel::ModelIdFromName("PINHOLE"), 1);
  EXPECT_EQ(CameraModel::ModelIdFromName("SIMPLE_RADIAL"), 2);
  EXPECT_EQ(CameraModel::ModelIdFromName("RADIAL"), 3);
  EXPECT_EQ(CameraModel::ModelIdFromName("OPENCV"), 4);
  EXPECT_EQ(CameraModel::ModelIdFromName("FULL_OPENCV"), 6);
  EXPECT_EQ(CameraModel::ModelIdFromName("FISHEYE"), -1);
  EXPECT_EQ(CameraModel::NumParams(4), 8);
  EXPECT_EQ(CameraModel::NumParams(5), -1);
}

void ExpectInvalid(const StatusOr<CameraModel>& camera, const std::string& mentions) {
  ASSERT_FALSE(camera.ok());
  EXPECT_EQ(camera.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(camera.status().message().find(mentions), std::string::npos) << camera.status().message();
}

TEST(CameraModelTest, RejectsInvalidParameters) {
  ExpectInvalid(CameraModel::Create(5, 640, 480, {1, 2, 3}), "model id 5");
  ExpectInvalid(CameraModel::Create("NOPE", 640, 480, {1, 2, 3}), "NOPE");
  ExpectInvalid(CameraModel::Create(0, 640, 480, {500.0, 320.0}), "expected 3");
  ExpectInvalid(CameraModel::Create(0, 0, 480, {500.0, 320.0, 240.0}), "width");
  ExpectInvalid(CameraModel::Create(0, 640, 480, {-500.0, 320.0, 240.0}), "focal f");
  ExpectInvalid(CameraModel::Create(1, 640, 480, {500.0, 0.0, 320.0, 240.0}), "focal fy");
  ExpectInvalid(CameraModel::Create(0, 640, 480, {500.0, 700.0, 240.0}), "cx");
  ExpectInvalid(CameraModel::Create(0, 640, 480, {500.0, 320.0, -1.0}), "cy");
  ExpectInvalid(CameraModel::Create(2, 640, 480, {500.0, 320.0, 240.0, std::nan("")}), "param k");
  ExpectInvalid(CameraModel::Create(0, 640, 480, {INFINITY, 320.0, 240.0}), "not finite");
}


// Issue 13: absurd distortion was accepted (SIMPLE_RADIAL k = 1e10 gave a "success" with the
// camera 90 km away); every model's coefficients are range-checked, naming the parameter.
TEST(CameraModelTest, RefusesDistortionOutsideItsRange) {
  struct Case {
    const char* model;
    std::vector<double> params;
    const char* parameter;
  };
  const std::vector<Case> cases = {
      {"SIMPLE_RADIAL", {1000, 640, 480, 1e10}, "k = 1e+10"},
      {"SIMPLE_RADIAL", {1000, 640, 480, -1e6}, "k = -1e+06"},
      {"SIMPLE_RADIAL", {1000, 640, 480, 1e300}, "k = 1e+300"},
      {"RADIAL", {1000, 640, 480, 0.1, -11}, "k2 = -11"},
      {"OPENCV", {1000, 1000, 640, 480, 0.1, 0.01, 1.5, 0}, "p1 = 1.5"},
      {"FULL_OPENCV", {1000, 1000, 640, 480, 0.1, 0.01, 0, 0, 0, 0, 0, 20}, "k6 = 20"},
  };
  for (const Case& c : cases) {
    const auto camera = CameraModel::Create(c.model, 1280, 960, c.params);
    ASSERT_FALSE(camera.ok()) << c.model << " " << c.parameter;
    EXPECT_EQ(camera.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(camera.status().message().find(c.parameter), std::string::npos) << camera.status().message();
    EXPECT_NE(camera.status().message().find("outside"), std::string::npos) << camera.status().message();
  }
  // The bounds themselves are accepted.
  EXPECT_TRUE(CameraModel::Create("SIMPLE_RADIAL", 1280, 960, {1000, 640, 480, kMaxRadialCoefficient}).ok());
  EXPECT_TRUE(CameraModel::Create("OPENCV", 1280, 960,
                                  {1000, 1000, 640, 480, -kMaxRadialCoefficient, 0, kMaxTangentialCoefficient, 0})
                  .ok());
}

// Inside the range a distortion can still fold over within the image (k < 0: the distorted
// radius peaks at r = 1 / sqrt(-3k)); a pixel beyond the fold has no undistorted position and is
// reported as such instead of returning the last Newton iterate.
TEST(CameraModelTest, UndistortionFailureIsReportedPerKeypoint) {
  // f = 500 on a 1280 x 960 image: the corner is at r = 1.6; k = -1 folds at r = 0.577, where the
  // distorted radius is 0.385 (192 px from the centre).
  const CameraModel camera = *CameraModel::Create("SIMPLE_RADIAL", 1280, 960, {500, 640, 480, -1.0});
  EXPECT_TRUE(camera.ImageToNormalized({640 + 150, 480}).has_value());   // inside the fold
  EXPECT_FALSE(camera.ImageToNormalized({640 + 250, 480}).has_value());  // beyond: no preimage
  EXPECT_FALSE(camera.ImageToNormalized({1280, 960}).has_value());
}

TEST(CameraModelTest, SupportedModelNamesListEveryModelCreateAccepts) {
  const std::string names = CameraModel::SupportedModelNames();
  EXPECT_EQ(names, "SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV");
  for (int id = 0; id < 12; ++id) {
    const std::string name = CameraModel::ModelName(id);
    EXPECT_EQ(!name.empty(), names.find(name.empty() ? "@" : name) != std::string::npos) << id;
  }
  const auto unknown = CameraModel::Create("OPENCV_FISHEYE", 100, 100, {1, 1, 50, 50, 0, 0, 0, 0});
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find(names), std::string::npos) << unknown.status().message();
}

}  // namespace
}  // namespace cpfloc
