#include "build/scene_placement.h"

#include <gtest/gtest.h>

namespace cpfloc {
namespace {

Eigen::AlignedBox3d Box(double x0, double y0, double z0, double x1, double y1, double z1) {
  return Eigen::AlignedBox3d(Eigen::Vector3d(x0, y0, z0), Eigen::Vector3d(x1, y1, z1));
}

TEST(ScenePlacementTest, FirstSceneStays) {
  EXPECT_EQ(PlaceBeside(Eigen::AlignedBox3d(), Box(-5, -5, -5, 5, 5, 5), 1000.0),
            Eigen::Vector3d::Zero());
}

TEST(ScenePlacementTest, NextSceneStartsOneGapPastThePlacedOnesCentredInYz) {
  const Eigen::AlignedBox3d placed = Box(-10, 0, 2, 30, 20, 8);
  const Eigen::AlignedBox3d scene = Box(100, -50, -1, 140, 50, 1);
  const Eigen::Vector3d offset = PlaceBeside(placed, scene, 1000.0);
  const Eigen::AlignedBox3d moved = scene.translated(offset);
  EXPECT_DOUBLE_EQ(moved.min().x(), 1030.0);
  EXPECT_DOUBLE_EQ(moved.center().y(), placed.center().y());
  EXPECT_DOUBLE_EQ(moved.center().z(), placed.center().z());
  EXPECT_NEAR(BoxDistance(placed, moved), 1000.0, 1e-9);
}

TEST(ScenePlacementTest, EveryPairOfScenesKeepsTheGap) {
  const std::vector<Eigen::AlignedBox3d> scenes = {Box(0, 0, 0, 10, 10, 10),
                                                   Box(-500, -3, 0, 500, 3, 40),
                                                   Box(5, 5, 5, 6, 6, 6),
                                                   Box(-1e4, -1e4, -10, 1e4, 1e4, 10)};
  const double gap = 250.0;
  Eigen::AlignedBox3d placed;
  std::vector<Eigen::AlignedBox3d> moved;
  for (const auto& scene : scenes) {
    moved.push_back(scene.translated(PlaceBeside(placed, scene, gap)));
    placed.extend(moved.back());
  }
  EXPECT_TRUE(moved[0].isApprox(scenes[0]));
  for (size_t a = 0; a < moved.size(); ++a) {
    for (size_t b = a + 1; b < moved.size(); ++b) {
      EXPECT_GE(BoxDistance(moved[a], moved[b]), gap - 1e-9) << a << " " << b;
    }
  }
}

TEST(ScenePlacementTest, BoxDistance) {
  EXPECT_EQ(BoxDistance(Box(0, 0, 0, 1, 1, 1), Box(0.5, 0.5, 0.5, 2, 2, 2)), 0.0);
  EXPECT_DOUBLE_EQ(BoxDistance(Box(0, 0, 0, 1, 1, 1), Box(4, 5, 1, 6, 6, 2)), 5.0);
  EXPECT_DOUBLE_EQ(BoxDistance(Box(4, 5, 1, 6, 6, 2), Box(0, 0, 0, 1, 1, 1)), 5.0);
}

}  // namespace
}  // namespace cpfloc
