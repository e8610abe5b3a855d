// The image-centre index (model format version 2): its radius search equals a brute-force scan,
// the writer stores it and the loader exposes it, and a version-1 file (written without it)
// still loads, with an empty index.
#include "model/image_centre_index.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include <Eigen/Geometry>

#include "model/format.h"
#include "model/model.h"
#include "model/model_writer.h"
#include "model/model_fixtures.h"

namespace cpfloc {
namespace {

std::vector<ModelImageInfo> RandomImages(size_t count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> position(-500, 500), angle(-3.14, 3.14);
  std::vector<ModelImageInfo> images(count);
  for (ModelImageInfo& image : images) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitZ()));
    const Eigen::Vector3d centre(position(rng), position(rng), 0.1 * position(rng));
    const Eigen::Vector3d t = -(q.toRotationMatrix() * centre);
    image.cam_from_world_rotation = {q.w(), q.x(), q.y(), q.z()};
    image.cam_from_world_translation = {t.x(), t.y(), t.z()};
  }
  return images;
}

TEST(ImageCentreIndexTest, RadiusSearchEqualsBruteForce) {
  for (size_t count : {0u, 1u, 2u, 7u, 1000u}) {
    const auto images = RandomImages(count, static_cast<uint32_t>(count) + 3);
    const std::array<double, 3> origin{100, -50, 2};
    const ImageCentreIndexArrays arrays = BuildImageCentreIndex(images, origin);
    const ImageCentreIndexView index{arrays.centres_xyz, arrays.kd_order};
    ASSERT_TRUE(ValidateImageCentreIndex(index, static_cast<uint32_t>(count), "index").ok());
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> position(-600, 600), radius(0.5, 300);
    for (int trial = 0; trial < 50; ++trial) {
      const Eigen::Vector3d query(position(rng), position(rng), 0);
      const double r = radius(rng);
      std::vector<uint32_t> found, expected;
      index.ForEachWithin(query, r, [&](uint32_t image) { found.push_back(image); });
      for (uint32_t i = 0; i < count; ++i) {
        if ((index.centre(i) - query).norm() <= r) expected.push_back(i);
      }
      std::sort(found.begin(), found.end());
      EXPECT_EQ(found, expected) << "count " << count << " trial " << trial;
    }
  }
}

TEST(ImageCentreIndexTest, CentresAreTheCameraCentresMinusTheOrigin) {
  const auto images = RandomImages(5, 2);
  const std::array<double, 3> origin{10, 20, 30};
  const ImageCentreIndexArrays arrays = BuildImageCentreIndex(images, origin);
  const ImageCentreIndexView index{arrays.centres_xyz, arrays.kd_order};
  for (uint32_t i = 0; i < images.size(); ++i) {
    const auto& q = images[i].cam_from_world_rotation;
    const auto& t = images[i].cam_from_world_translation;
    const Eigen::Vector3d centre =
        -(Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix().transpose() * Eigen::Vector3d(t[0], t[1], t[2]));
    EXPECT_LE((index.centre(i) + Eigen::Vector3d(10, 20, 30) - centre).norm(), 1e-3);
  }
}

TEST(ImageCentreIndexTest, WriterStoresItAndVersionOneFilesLoadWithout) {
  const ModelContent content = testing::MakeFixtureContent();
  const std::string v2 = ::testing::TempDir() + "/index_v2.cpfm";
  const std::string v1 = ::testing::TempDir() + "/index_v1.cpfm";
  ASSERT_TRUE(WriteModel(content, v2).ok());
  WriteModelOptions old;
  old.format_version = 1;
  ASSERT_TRUE(WriteModel(content, v1, old).ok());

  auto current = Model::Open(v2);
  ASSERT_TRUE(current.ok()) << current.status().ToString();
  EXPECT_EQ((*current)->format_version(), model_format::kFormatVersion);
  EXPECT_EQ((*current)->image_centre_index().num_images(), content.images.size());

  auto previous = Model::Open(v1);
  ASSERT_TRUE(previous.ok()) << previous.status().ToString();
  EXPECT_EQ((*previous)->format_version(), 1u);
  EXPECT_TRUE((*previous)->image_centre_index().empty());
  EXPECT_EQ((*previous)->sections().size() + 2, (*current)->sections().size());
  // The rest is the same model.
  auto a = ReadModelContent(**current);
  auto b = ReadModelContent(**previous);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->entry_signatures, b->entry_signatures);
  EXPECT_EQ(a->point_image_ids, b->point_image_ids);

  old.format_version = model_format::kFormatVersion + 1;
  const Status refused = WriteModel(content, v1 + ".bad", old);
  EXPECT_EQ(refused.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(refused.message().find("format_version is " + std::to_string(old.format_version)),
            std::string::npos)
      << refused.message();
}

}  // namespace
}  // namespace cpfloc
