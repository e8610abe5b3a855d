// LocationPrior validation (every field named), its RANSAC constraint, and the priors file.
#include "pipeline/location_prior.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>

#include "pipeline/prior_file.h"

namespace cpfloc {
namespace {

LocationPrior Valid() {
  LocationPrior prior;
  prior.position = {1, 2, 3};
  prior.radius_m = 50;
  return prior;
}

void ExpectInvalid(const LocationPrior& prior, const std::string& field) {
  const Status status = ValidateLocationPrior(prior);
  ASSERT_FALSE(status.ok()) << field;
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find(field), std::string::npos) << status.message();
}

TEST(LocationPriorTest, ValidPriorsPass) {
  EXPECT_TRUE(ValidateLocationPrior(Valid()).ok());
  LocationPrior rotation = Valid();
  rotation.cam_from_world_rotation = std::array<double, 4>{1, 0, 0, 0};
  rotation.max_angle_deg = 10;
  EXPECT_TRUE(ValidateLocationPrior(rotation).ok());
  LocationPrior gravity = Valid();
  gravity.gravity_camera = std::array<double, 3>{0, 1, 0};
  gravity.gravity_world = std::array<double, 3>{0, 0, -1};
  gravity.max_angle_deg = 180;
  EXPECT_TRUE(ValidateLocationPrior(gravity).ok());
}

TEST(LocationPriorTest, BadFieldsAreNamed) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  LocationPrior p = Valid();
  p.position[1] = nan;
  ExpectInvalid(p, "prior.position");
  p = Valid();
  p.radius_m = -1;
  ExpectInvalid(p, "prior.radius_m");
  p.radius_m = nan;
  ExpectInvalid(p, "prior.radius_m is NaN");
  p.radius_m = 0;
  ExpectInvalid(p, "prior.radius_m");
  p = Valid();
  p.cam_from_world_rotation = std::array<double, 4>{1, 1, 0, 0};
  p.max_angle_deg = 10;
  ExpectInvalid(p, "prior.cam_from_world_rotation has norm 1.414");
  p.cam_from_world_rotation = std::array<double, 4>{1, 0, 0, 0};
  for (double angle : {0.0, -5.0, 181.0, nan}) {
    p.max_angle_deg = angle;
    ExpectInvalid(p, "prior.max_angle_deg");
  }
  p = Valid();
  p.gravity_camera = std::array<double, 3>{0, 1, 0};
  p.max_angle_deg = 10;
  ExpectInvalid(p, "prior.gravity_world is missing");
  p.gravity_world = std::array<double, 3>{0, 0, 0};
  ExpectInvalid(p, "prior.gravity_world has length 0");
}

TEST(LocationPriorTest, ConstraintAdmitsPosesInsideTheBallAndWithinTheAngle) {
  LocationPrior prior = Valid();
  prior.position = {110, 20, 30};
  prior.radius_m = 5;
  prior.cam_from_world_rotation = std::array<double, 4>{1, 0, 0, 0};
  prior.max_angle_deg = 10;
  const double origin[3] = {100, 0, 0};
  const PoseConstraint constraint = ToPoseConstraint(prior, origin);
  EXPECT_TRUE(constraint.centre.isApprox(Eigen::Vector3d(10, 20, 30)));
  CameraPose pose;  // identity rotation, centre = -t
  pose.translation = -Eigen::Vector3d(12, 20, 30);
  EXPECT_TRUE(constraint.Admits(pose));
  pose.translation = -Eigen::Vector3d(16, 20, 30);  // 6 m away
  EXPECT_FALSE(constraint.Admits(pose));
  const Eigen::Vector3d centre(10, 20, 30);
  for (const auto& [degrees, admitted] : {std::pair{8.0, true}, std::pair{12.0, false}}) {
    pose.rotation = Eigen::AngleAxisd(degrees * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    pose.translation = -pose.rotation * centre;
    EXPECT_EQ(constraint.Admits(pose), admitted) << degrees;
  }
}

TEST(LocationPriorTest, GravityConstraintChecksOnlyTheDownDirection) {
  LocationPrior prior = Valid();
  prior.position = {0, 0, 0};
  prior.gravity_world = std::array<double, 3>{0, 0, -1};
  prior.gravity_camera = std::array<double, 3>{0, 0, -1};  // an identity camera sees down as -z
  prior.max_angle_deg = 5;
  const double origin[3] = {0, 0, 0};
  const PoseConstraint constraint = ToPoseConstraint(prior, origin);
  CameraPose pose;
  pose.rotation = Eigen::AngleAxisd(1.5, Eigen::Vector3d::UnitZ()).toRotationMatrix();  // yaw: free
  EXPECT_TRUE(constraint.Admits(pose));
  pose.rotation = Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()).toRotationMatrix();  // 11.5 deg tilt
  EXPECT_FALSE(constraint.Admits(pose));
}

TEST(PriorFileTest, ReadsPositionsRotationsAndNamesBadLines) {
  const std::string path = ::testing::TempDir() + "/priors.txt";
  {
    std::ofstream out(path);
    out << "# comment\n\na.jpg 1 2 3 20\nb.jpg 4 5 6 7.5 1 0 0 0 15\n";
  }
  auto priors = ReadPriorFile(path);
  ASSERT_TRUE(priors.ok()) << priors.status().ToString();
  ASSERT_EQ(priors->size(), 2u);
  EXPECT_EQ(priors->at("a.jpg").radius_m, 20);
  EXPECT_FALSE(priors->at("a.jpg").cam_from_world_rotation.has_value());
  EXPECT_EQ(priors->at("b.jpg").max_angle_deg, 15);
  ASSERT_TRUE(priors->at("b.jpg").cam_from_world_rotation.has_value());

  for (const auto& [line, message] :
       {std::pair{"c.jpg 1 2 3\n", "priors.txt:1: 3 values"},
        std::pair{"c.jpg 1 2 x 4\n", "'x' is not a number"},
        std::pair{"c.jpg 1 2 3 -4\n", "prior.radius_m is -4"},
        std::pair{"c.jpg 1 2 3 4 2 0 0 0 10\n", "cam_from_world_rotation has norm 2"},
        std::pair{"c.jpg 1 2 3 4\nc.jpg 1 2 3 4\n", "a second prior for 'c.jpg'"}}) {
    {
      std::ofstream out(path);
      out << line;
    }
    const auto bad = ReadPriorFile(path);
    ASSERT_FALSE(bad.ok()) << line;
    EXPECT_NE(bad.status().message().find(message), std::string::npos) << bad.status().message();
  }
  EXPECT_EQ(ReadPriorFile(path + ".missing").status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace cpfloc
