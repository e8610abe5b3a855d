#include "synth/synth_writer.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "colmap/database.h"
#include "colmap/pose_file.h"
#include "colmap/query_list.h"
#include "colmap/reconstruction_io.h"
#include "synth/scene_generator.h"
#include "test_support/datasets.h"
#include "util/progress.h"

namespace cpfloc::synth {
namespace {

namespace fs = std::filesystem;

SynthOptions TinyOptions() {
  SynthOptions options;
  options.num_points = 1500;
  options.num_images = 16;
  options.mean_track_length = 4.0;
  options.num_queries = 2;
  options.features_per_query = 800;
  options.seed = 5;
  return options;
}

class SynthWriterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Progress::SetQuiet(true);
    root_ = testing::MakeTempDir("synth_writer");
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(root_, ec);
  }
  std::string root_;
};

void ExpectReadableDataset(const SyntheticScene& scene, const std::string& out, colmap::ModelFormat format) {
  auto model = colmap::ReadReconstruction(out + "/map", format);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ(model->cameras.size(), 1u);
  EXPECT_EQ(model->images.size(), scene.reconstruction.images.size());
  EXPECT_EQ(model->points3D.size(), scene.reconstruction.points3D.size());
  size_t observations = 0, expected_observations = 0;
  for (const auto& [id, point] : model->points3D) observations += point.track.size();
  for (const auto& [id, point] : scene.reconstruction.points3D) expected_observations += point.track.size();
  EXPECT_EQ(observations, expected_observations);

  auto database = colmap::FeatureDatabase::OpenReadOnly(out + "/map/database.db");
  ASSERT_TRUE(database.ok()) << database.status().ToString();
  auto images = (*database)->ReadImages();
  ASSERT_TRUE(images.ok());
  EXPECT_EQ(images->size(), model->images.size());
  for (const colmap::DatabaseImage& row : *images) {
    const colmap::Image& image = model->images.at(row.image_id);
    EXPECT_EQ(row.name, image.name);
    auto keypoints = (*database)->ReadKeypoints(row.image_id);
    auto descriptors = (*database)->ReadDescriptors(row.image_id);
    ASSERT_TRUE(keypoints.ok() && descriptors.ok());
    ASSERT_EQ(keypoints->num_keypoints, image.points2D.size());  // point2D_idx indexes rows
    EXPECT_EQ(keypoints->cols, 6u);
    EXPECT_EQ(descriptors->num_descriptors, image.points2D.size());
    for (uint32_t j = 0; j < keypoints->num_keypoints; ++j) {
      ASSERT_NEAR(keypoints->x(j), image.points2D[j].xy.x(), 1e-3);
      ASSERT_NEAR(keypoints->y(j), image.points2D[j].xy.y(), 1e-3);
    }
  }

  auto names = colmap::ReadQueryList(out + "/queries/query_list.txt");
  auto intrinsics = colmap::ReadQueryList(out + "/queries/queries_with_intrinsics.txt");
  auto poses = colmap::ReadPoseFile(out + "/queries/reference_poses.txt");
  ASSERT_TRUE(names.ok() && intrinsics.ok() && poses.ok());
  ASSERT_EQ(names->size(), scene.queries.size());
  ASSERT_EQ(intrinsics->size(), scene.queries.size());
  ASSERT_EQ(poses->size(), scene.queries.size());
  for (size_t q = 0; q < scene.queries.size(); ++q) {
    EXPECT_EQ((*names)[q].name, scene.queries[q].name);
    ASSERT_TRUE((*intrinsics)[q].camera.has_value());
    EXPECT_EQ((*intrinsics)[q].camera->model, colmap::CameraModelId::kSimpleRadial);
    EXPECT_LT(((*poses)[q].cam_from_world_translation - scene.queries[q].cam_from_world_translation).norm(), 1e-6);
  }
  auto query_db = colmap::FeatureDatabase::OpenReadOnly(out + "/queries/query_features.db");
  ASSERT_TRUE(query_db.ok());
  auto query_images = (*query_db)->ReadImages();
  ASSERT_TRUE(query_images.ok());
  ASSERT_EQ(query_images->size(), scene.queries.size());
  for (const colmap::DatabaseImage& row : *query_images) {
    EXPECT_EQ(model->images.count(row.image_id), 0u) << "query id collides with a map id";
    auto keypoints = (*query_db)->ReadKeypoints(row.image_id);
    ASSERT_TRUE(keypoints.ok());
    EXPECT_EQ(keypoints->num_keypoints, 800u);
  }
  EXPECT_TRUE(fs::exists(out + "/map/map_image_list.txt"));
  EXPECT_TRUE(fs::exists(out + "/queries/true_correspondences.txt"));
  std::ifstream json(out + "/synth_options.json");
  std::string text((std::istreambuf_iterator<char>(json)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"seed\": 5"), std::string::npos);
  EXPECT_TRUE(fs::exists(out + "/SYNTH.md"));
}

TEST_F(SynthWriterTest, WritesAReadableTextDataset) {
  const SynthOptions options = TinyOptions();
  auto scene = GenerateScene(options);
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  const std::string out = root_ + "/out";
  ASSERT_TRUE(WriteSyntheticDataset(*scene, options, out).ok());
  EXPECT_TRUE(fs::exists(out + "/map/points3D.txt"));
  ExpectReadableDataset(*scene, out, colmap::ModelFormat::kText);
}

TEST_F(SynthWriterTest, WritesABinaryModelIntoAnEmptyExistingDirectory) {
  SynthOptions options = TinyOptions();
  options.binary = true;
  const std::string out = root_ + "/empty";
  fs::create_directories(out);
  ASSERT_TRUE(RunSynth(options, out).ok());
  EXPECT_TRUE(fs::exists(out + "/map/points3D.bin"));
  EXPECT_FALSE(fs::exists(out + "/map/points3D.txt"));
  auto scene = GenerateScene(options);
  ASSERT_TRUE(scene.ok());
  ExpectReadableDataset(*scene, out, colmap::ModelFormat::kBinary);
}

TEST_F(SynthWriterTest, QueriesOnlyWritesNoMap) {
  SynthOptions options = TinyOptions();
  options.queries_only = true;
  options.features_per_query = 500;
  const std::string out = root_ + "/queries_only";
  ASSERT_TRUE(RunSynth(options, out).ok());
  EXPECT_FALSE(fs::exists(out + "/map"));
  auto poses = colmap::ReadPoseFile(out + "/queries/reference_poses.txt");
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  EXPECT_EQ(poses->size(), options.num_queries);
  auto database = colmap::FeatureDatabase::OpenReadOnly(out + "/queries/query_features.db");
  ASSERT_TRUE(database.ok());
  auto images = (*database)->ReadImages();
  ASSERT_TRUE(images.ok());
  ASSERT_EQ(images->size(), options.num_queries);
  auto keypoints = (*database)->ReadKeypoints(images->front().image_id);
  ASSERT_TRUE(keypoints.ok());
  EXPECT_EQ(keypoints->num_keypoints, 500u);
}

TEST_F(SynthWriterTest, RefusesANonEmptyDirectoryAndLeavesItAlone) {
  const std::string out = root_ + "/busy";
  fs::create_directories(out);
  std::ofstream(out + "/keep.txt") << "mine";
  const Status status = RunSynth(TinyOptions(), out);
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(status.message().find(out), std::string::npos) << status.message();
  EXPECT_TRUE(fs::exists(out + "/keep.txt"));
  EXPECT_EQ(std::distance(fs::directory_iterator(out), fs::directory_iterator()), 1);
}

TEST_F(SynthWriterTest, LeavesNothingBehindWhenWritingFails) {
  const SynthOptions options = TinyOptions();
  auto scene = GenerateScene(options);
  ASSERT_TRUE(scene.ok());
  // Corrupt the scene so that the database step fails after the model files were written.
  scene->prototypes.resize(128 * 10);
  const std::string out = root_ + "/failed";
  const Status status = WriteSyntheticDataset(*scene, options, out);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("prototype"), std::string::npos) << status.message();
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(std::distance(fs::directory_iterator(root_), fs::directory_iterator()), 0)
      << "a temporary directory was left behind";
}

TEST_F(SynthWriterTest, InvalidOptionsWriteNothing) {
  SynthOptions options = TinyOptions();
  options.outlier_fraction = 2.0;
  const std::string out = root_ + "/never";
  EXPECT_FALSE(RunSynth(options, out).ok());
  EXPECT_FALSE(fs::exists(out));
}

// Scale run, not part of the suite: --gtest_also_run_disabled_tests, output under $TMPDIR.
TEST_F(SynthWriterTest, DISABLED_DubrovnikScale) {
  SynthOptions options;
  options.num_points = 1890000;
  options.num_images = 6044;
  options.num_queries = 100;
  options.features_per_query = 5000;
  Progress::SetQuiet(false);
  const char* out = std::getenv("CPFLOC_SYNTH_SCALE_OUT");
  ASSERT_TRUE(RunSynth(options, out != nullptr ? out : root_ + "/dubrovnik").ok());
}

}  // namespace
}  // namespace cpfloc::synth
