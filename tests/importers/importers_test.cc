// Bundler and NVM files written here from a small scene with known poses, imported, and read
// back as COLMAP: poses, intrinsics and every observation's reprojection must agree.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "build/model_builder.h"
#include "colmap/database.h"
#include "colmap/reconstruction_io.h"
#include "importers/bundler_importer.h"
#include "importers/lowe_key_file.h"
#include "importers/nvm_importer.h"
#include "test_support/datasets.h"

namespace cpfloc::importers {
namespace {

constexpr int kWidth = 640, kHeight = 480;
constexpr double kFocal = 500.0;

struct TruthCamera {
  Eigen::Quaterniond rotation;  // cam_from_world (COLMAP)
  Eigen::Vector3d translation;
};

// Three cameras around a cloud of points in front of them; each point seen by every camera.
struct Scene {
  std::vector<TruthCamera> cameras;
  std::vector<Eigen::Vector3d> points;
  // Per camera: the key file (one keypoint per point, shuffled order) and key index per point.
  std::vector<LoweKeypoints> keys;
  std::vector<std::vector<uint32_t>> key_of_point;
};

Eigen::Vector2d Project(const TruthCamera& c, const Eigen::Vector3d& x) {
  const Eigen::Vector3d p = c.rotation * x + c.translation;
  return {kFocal * p.x() / p.z() + kWidth / 2.0, kFocal * p.y() / p.z() + kHeight / 2.0};
}

Scene MakeScene(int num_points) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Scene s;
  for (int c = 0; c < 3; ++c) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(0.1 * (c - 1), Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(0.05 * c, Eigen::Vector3d::UnitX()));
    const Eigen::Vector3d centre(0.8 * (c - 1), 0.1 * c, -0.2 * c);
    s.cameras.push_back({q, -(q * centre)});
  }
  while (static_cast<int>(s.points.size()) < num_points) {
    const Eigen::Vector3d x(2.0 * u(rng), 1.5 * u(rng), 8.0 + 2.0 * u(rng));
    bool inside = true;
    for (const auto& c : s.cameras) {
      const Eigen::Vector2d p = Project(c, x);
      inside = inside && p.x() > 5 && p.x() < kWidth - 5 && p.y() > 5 && p.y() < kHeight - 5;
    }
    if (inside) s.points.push_back(x);
  }
  std::uniform_int_distribution<int> byte(0, 120);
  for (const auto& c : s.cameras) {
    LoweKeypoints keys;
    std::vector<uint32_t> order(s.points.size());
    for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), rng);
    std::vector<uint32_t> key_of_point(s.points.size());
    for (uint32_t k = 0; k < order.size(); ++k) {
      const Eigen::Vector2d p = Project(c, s.points[order[k]]);
      keys.xy.push_back(static_cast<float>(p.x()));
      keys.xy.push_back(static_cast<float>(p.y()));
      keys.scale.push_back(2.0f);
      keys.orientation.push_back(0.5f);
      for (int d = 0; d < 128; ++d) keys.descriptors.push_back(static_cast<uint8_t>(byte(rng)));
      key_of_point[order[k]] = k;
    }
    // Key files store positions to 9 digits; use what reads back as the truth.
    s.keys.push_back(std::move(keys));
    s.key_of_point.push_back(std::move(key_of_point));
  }
  return s;
}

class ImportersTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("cpfloc-importers");
    scene_ = MakeScene(200);
    std::filesystem::create_directories(dir_ + "/images");
    for (size_t c = 0; c < scene_.cameras.size(); ++c) {
      ASSERT_TRUE(WriteLoweKeyFile(scene_.keys[c], dir_ + "/images/" + Name(c, ".key")).ok());
      const auto back = ReadLoweKeyFile(dir_ + "/images/" + Name(c, ".key"));
      ASSERT_TRUE(back.ok()) << back.status().ToString();
      scene_.keys[c] = *back;
    }
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  static std::string Name(size_t c, const char* extension) {
    return "img" + std::to_string(c) + extension;
  }

  // Measurement of point p in camera c relative to the principal point (x right, y down).
  Eigen::Vector2d Centred(size_t c, size_t p) const {
    const uint32_t k = scene_.key_of_point[c][p];
    return {scene_.keys[c].xy[2 * k] - kWidth / 2.0, scene_.keys[c].xy[2 * k + 1] - kHeight / 2.0};
  }

  void ExpectMatchesScene(const std::string& out_dir) {
    const auto reconstruction = colmap::ReadReconstructionText(out_dir);
    ASSERT_TRUE(reconstruction.ok()) << reconstruction.status().ToString();
    ASSERT_EQ(reconstruction->images.size(), scene_.cameras.size());
    ASSERT_EQ(reconstruction->points3D.size(), scene_.points.size());
    for (const auto& [id, image] : reconstruction->images) {
      const TruthCamera& truth = scene_.cameras[id - 1];
      EXPECT_LT(image.cam_from_world_rotation.angularDistance(truth.rotation), 1e-9);
      EXPECT_LT((image.cam_from_world_translation - truth.translation).norm(), 1e-9);
      const colmap::Camera& camera = reconstruction->cameras.at(image.camera_id);
      EXPECT_EQ(camera.width, static_cast<uint64_t>(kWidth));
      EXPECT_EQ(camera.height, static_cast<uint64_t>(kHeight));
      EXPECT_NEAR(camera.params[0], kFocal, 1e-9);
      EXPECT_NEAR(camera.params[1], kWidth / 2.0, 1e-6);
      EXPECT_NEAR(camera.params[2], kHeight / 2.0, 1e-6);
    }
    // Every track element reprojects onto its keypoint (pinhole: the distortion is zero).
    for (const auto& [id, point] : reconstruction->points3D) {
      ASSERT_EQ(point.track.size(), 3u);
      for (const auto& element : point.track) {
        const auto& image = reconstruction->images.at(element.image_id);
        const Eigen::Vector3d p = image.cam_from_world_rotation * point.xyz + image.cam_from_world_translation;
        const Eigen::Vector2d projected(kFocal * p.x() / p.z() + kWidth / 2.0,
                                        kFocal * p.y() / p.z() + kHeight / 2.0);
        EXPECT_LT((projected - image.points2D[element.point2D_idx].xy).norm(), 1e-3);
      }
    }
    const auto database = colmap::FeatureDatabase::OpenReadOnly(out_dir + "/database.db");
    ASSERT_TRUE(database.ok());
    const auto descriptors = (*database)->ReadDescriptors(1);
    ASSERT_TRUE(descriptors.ok());
    EXPECT_EQ(descriptors->data, scene_.keys[0].descriptors);
  }

  std::string dir_;
  Scene scene_;
};

TEST_F(ImportersTest, BundlerRoundTripAndBuild) {
  {
    std::ofstream list(dir_ + "/list.txt");
    for (size_t c = 0; c < scene_.cameras.size(); ++c) list << "images/" << Name(c, ".jpg") << " 0 " << kFocal << "\n";
    list << "images/unregistered.jpg\n";
    std::ofstream bundle(dir_ + "/bundle.out");
    bundle.precision(17);
    bundle << "# Bundle file v0.3\n" << scene_.cameras.size() + 1 << " " << scene_.points.size() << "\n";
    const Eigen::Matrix3d flip = Eigen::Vector3d(1, -1, -1).asDiagonal();
    for (const auto& c : scene_.cameras) {
      const Eigen::Matrix3d R = flip * c.rotation.toRotationMatrix();
      const Eigen::Vector3d t = flip * c.translation;
      bundle << kFocal << " 0 0\n";
      for (int r = 0; r < 3; ++r) bundle << R(r, 0) << " " << R(r, 1) << " " << R(r, 2) << "\n";
      bundle << t.x() << " " << t.y() << " " << t.z() << "\n";
    }
    bundle << "0 0 0\n0 0 0\n0 0 0\n0 0 0\n0 0 0\n";  // unregistered camera
    for (size_t p = 0; p < scene_.points.size(); ++p) {
      const auto& x = scene_.points[p];
      bundle << x.x() << " " << x.y() << " " << x.z() << "\n128 128 128\n3";
      for (size_t c = 0; c < 3; ++c) {
        const Eigen::Vector2d m = Centred(c, p);
        bundle << " " << c << " " << scene_.key_of_point[c][p] << " " << m.x() << " " << -m.y();  // y up
      }
      bundle << "\n";
    }
  }
  const std::string out = dir_ + "/colmap";
  const auto report = ImportBundler(dir_, out);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(report->num_images, 4u);
  EXPECT_EQ(report->num_registered, 3u);
  EXPECT_EQ(report->num_points, scene_.points.size());
  ExpectMatchesScene(out);

  // `cpfloc build` reads the import.
  BuildOptions build;
  build.sparse_dir = out;
  build.database_path = out + "/database.db";
  build.out_path = dir_ + "/model.cpfm";
  build.num_words = 8;
  build.num_threads = 1;
  const auto built = BuildModel(build);
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  EXPECT_EQ(built->num_points, scene_.points.size());
  EXPECT_EQ(built->num_images, 3u);
  EXPECT_NE(built->descriptor_kind.find("sift"), std::string::npos);
}

TEST_F(ImportersTest, NvmRoundTrip) {
  const std::string nvm = dir_ + "/model.nvm";
  {
    std::ofstream out(nvm);
    out.precision(17);
    out << "NVM_V3\n\n" << scene_.cameras.size() << "\n";
    for (size_t c = 0; c < scene_.cameras.size(); ++c) {
      const auto& q = scene_.cameras[c].rotation;
      const Eigen::Vector3d centre = -(q.conjugate() * scene_.cameras[c].translation);
      out << "images/" << Name(c, ".jpg") << " " << kFocal << " " << q.w() << " " << q.x() << " "
          << q.y() << " " << q.z() << " " << centre.x() << " " << centre.y() << " " << centre.z()
          << " 0 0\n";
    }
    out << scene_.points.size() << "\n";
    for (size_t p = 0; p < scene_.points.size(); ++p) {
      const auto& x = scene_.points[p];
      out << x.x() << " " << x.y() << " " << x.z() << " 10 20 30 3";
      for (size_t c = 0; c < 3; ++c) {
        const Eigen::Vector2d m = Centred(c, p);
        out << " " << c << " " << scene_.key_of_point[c][p] << " " << m.x() << " " << m.y();
      }
      out << "\n";
    }
  }
  const std::string out_dir = dir_ + "/colmap";
  const auto report = ImportNvm(nvm, out_dir);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(report->num_registered, 3u);
  ExpectMatchesScene(out_dir);
}

TEST_F(ImportersTest, ErrorsNameTheFileAndWhat) {
  {
    std::ofstream list(dir_ + "/list.txt");
    list << "images/img0.jpg\n";
    std::ofstream bundle(dir_ + "/bundle.out");
    bundle << "# Bundle file v0.3\n1 1\n500 0 0\n1 0 0\n0 1 0\n0 0 1\n0 0 0\n"
           << "0 0 5\n1 2 3\n1 0 99999 1.0 2.0\n";
  }
  const auto beyond = ImportBundler(dir_, dir_ + "/out1");
  ASSERT_FALSE(beyond.ok());
  EXPECT_NE(beyond.status().message().find("keypoint 99999"), std::string::npos) << beyond.status().message();
  {
    std::ofstream bundle(dir_ + "/bundle.out");
    bundle << "# Bundle file v0.3\n1 1\n500 0 0\n1 0 0\n0 one 0\n";
  }
  const auto malformed = ImportBundler(dir_, dir_ + "/out2");
  ASSERT_FALSE(malformed.ok());
  EXPECT_NE(malformed.status().message().find("bundle.out:5"), std::string::npos) << malformed.status().message();
  {
    std::ofstream nvm(dir_ + "/bad.nvm");
    nvm << "NVM_V3\n1\nimages/img0.jpg 500 2 0 0 0 0 0 0 0 0\n";
  }
  const auto nvm = ImportNvm(dir_ + "/bad.nvm", dir_ + "/out3");
  ASSERT_FALSE(nvm.ok());
  EXPECT_NE(nvm.status().message().find("bad.nvm:3"), std::string::npos) << nvm.status().message();
  {
    std::ofstream key(dir_ + "/images/broken.key");
    key << "1 128\n1 2 3 4\n 300";
  }
  const auto key = ReadLoweKeyFile(dir_ + "/images/broken.key");
  ASSERT_FALSE(key.ok());
  EXPECT_NE(key.status().message().find("300 outside 0..255"), std::string::npos) << key.status().message();
}

}  // namespace
}  // namespace cpfloc::importers
