// Helpers shared by the colmap tests: a small hand-made reconstruction and bitwise comparison.
#pragma once

#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

#include "colmap/reconstruction.h"

namespace cpfloc::colmap::testing {

inline bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

// Two cameras, three images, four points; every point2D with a point3D_id is in that point's track.
inline Reconstruction MakeSmallReconstruction() {
  Reconstruction r;
  r.cameras[1] = Camera{1,
                        CameraModelId::kSimpleRadial,
                        1600,
                        1067,
                        {1434.8531818960007, 792.03, 524.55, -0.0023774600854292701}};
  r.cameras[7] = Camera{
      7, CameraModelId::kOpenCV, 640, 480, {500.1, 501.2, 320.5, 240.25, 0.1, -0.01, 1e-4, -2e-5}};
  const auto make_image = [](uint32_t id, const char* name, uint32_t camera_id, double angle) {
    Image image;
    image.image_id = id;
    image.name = name;
    image.camera_id = camera_id;
    image.cam_from_world_rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(angle, Eigen::Vector3d(0.3, 0.5, 0.8).normalized()));
    image.cam_from_world_translation = Eigen::Vector3d(0.1 * id, -1.0 / 3.0, 12.75 + id);
    return image;
  };
  r.images[2] = make_image(2, "seq/0001.jpg", 1, 0.1);
  r.images[5] = make_image(5, "seq/0002.jpg", 7, -0.7);
  r.images[9] = make_image(9, "0003.jpg", 1, 2.5);  // no points2D at all
  auto& a = r.images[2].points2D;
  a = {{Eigen::Vector2d(10.5, 20.25), 100},
       {Eigen::Vector2d(1.0 / 3.0, 7.0), -1},
       {Eigen::Vector2d(300.125, 400.0), 101}};
  auto& b = r.images[5].points2D;
  b = {{Eigen::Vector2d(11.0, 21.0), 101},
       {Eigen::Vector2d(12.0, 22.0), 100},
       {Eigen::Vector2d(13.0, 23.0), 102},
       {Eigen::Vector2d(14.0, 24.0), 103}};
  r.points3D[100] =
      Point3D{100, Eigen::Vector3d(1.5, -2.25, 10.0), {255, 0, 17}, 0.37, {{2, 0}, {5, 1}}};
  r.points3D[101] =
      Point3D{101, Eigen::Vector3d(0.1, 0.2, 0.3), {1, 2, 3}, 1.0 / 7.0, {{5, 0}, {2, 2}}};
  r.points3D[102] = Point3D{102, Eigen::Vector3d(-5, 5, 1e-300), {9, 9, 9}, 0.0, {{5, 2}}};
  r.points3D[103] = Point3D{103, Eigen::Vector3d(4, 4, 4), {0, 0, 0}, 2.5, {{5, 3}}};
  return r;
}

inline void ExpectIdentical(const Reconstruction& a, const Reconstruction& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (const auto& [id, ca] : a.cameras) {
    ASSERT_EQ(b.cameras.count(id), 1u) << "camera " << id;
    const Camera& cb = b.cameras.at(id);
    EXPECT_EQ(ca.camera_id, cb.camera_id);
    EXPECT_EQ(ca.model, cb.model);
    EXPECT_EQ(ca.width, cb.width);
    EXPECT_EQ(ca.height, cb.height);
    ASSERT_EQ(ca.params.size(), cb.params.size());
    for (size_t i = 0; i < ca.params.size(); ++i)
      EXPECT_TRUE(SameBits(ca.params[i], cb.params[i])) << "camera " << id;
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (const auto& [id, ia] : a.images) {
    ASSERT_EQ(b.images.count(id), 1u) << "image " << id;
    const Image& ib = b.images.at(id);
    EXPECT_EQ(ia.image_id, ib.image_id);
    EXPECT_EQ(ia.name, ib.name);
    EXPECT_EQ(ia.camera_id, ib.camera_id);
    for (int k = 0; k < 4; ++k) {
      EXPECT_TRUE(
          SameBits(ia.cam_from_world_rotation.coeffs()[k], ib.cam_from_world_rotation.coeffs()[k]))
          << "image " << id;
    }
    for (int k = 0; k < 3; ++k) {
      EXPECT_TRUE(SameBits(ia.cam_from_world_translation[k], ib.cam_from_world_translation[k]))
          << "image " << id;
    }
    ASSERT_EQ(ia.points2D.size(), ib.points2D.size()) << "image " << id;
    size_t mismatches = 0;
    for (size_t i = 0; i < ia.points2D.size(); ++i) {
      const Point2D& pa = ia.points2D[i];
      const Point2D& pb = ib.points2D[i];
      if (!SameBits(pa.xy.x(), pb.xy.x()) || !SameBits(pa.xy.y(), pb.xy.y()) ||
          pa.point3D_id != pb.point3D_id)
        ++mismatches;
    }
    EXPECT_EQ(mismatches, 0u) << "image " << id;
  }
  ASSERT_EQ(a.points3D.size(), b.points3D.size());
  size_t mismatches = 0;
  for (const auto& [id, pa] : a.points3D) {
    const auto it = b.points3D.find(id);
    if (it == b.points3D.end()) {
      ++mismatches;
      continue;
    }
    const Point3D& pb = it->second;
    bool same = pa.point3D_id == pb.point3D_id && pa.rgb == pb.rgb &&
                SameBits(pa.error, pb.error) && pa.track.size() == pb.track.size();
    for (int k = 0; k < 3; ++k) same = same && SameBits(pa.xyz[k], pb.xyz[k]);
    for (size_t t = 0; same && t < pa.track.size(); ++t) {
      same = pa.track[t].image_id == pb.track[t].image_id &&
             pa.track[t].point2D_idx == pb.track[t].point2D_idx;
    }
    if (!same) ++mismatches;
  }
  EXPECT_EQ(mismatches, 0u);
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

}  // namespace cpfloc::colmap::testing
