#include "client/query_inputs.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "test_support/datasets.h"

namespace cpfloc::client {
namespace {

TEST(CameraFromFlags, NoneGivenIsNoCamera) {
  auto camera = CameraFromFlags("", {});
  ASSERT_TRUE(camera.ok());
  EXPECT_FALSE(camera->has_value());
}

TEST(CameraFromFlags, ParsesTheApiModels) {
  auto camera = CameraFromFlags("SIMPLE_RADIAL", {1434.85, 792.03, 524.55, -0.0024});
  ASSERT_TRUE(camera.ok()) << camera.status().ToString();
  ASSERT_TRUE(camera->has_value());
  EXPECT_EQ((*camera)->model, colmap::CameraModelId::kSimpleRadial);
  EXPECT_EQ((*camera)->params.size(), 4u);
  EXPECT_EQ((*camera)->width, 0u);
  EXPECT_TRUE(CameraFromFlags("PINHOLE", {1, 1, 2, 2}).ok());
}

TEST(CameraFromFlags, ErrorsNameTheFlag) {
  auto wrong_count = CameraFromFlags("SIMPLE_RADIAL", {1.0, 2.0});
  ASSERT_FALSE(wrong_count.ok());
  EXPECT_NE(wrong_count.status().message().find("--camera-params has 2 values"), std::string::npos)
      << wrong_count.status().ToString();
  auto unknown = CameraFromFlags("BARREL", {1.0});
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("--camera-model is 'BARREL'"), std::string::npos);
  auto not_in_api = CameraFromFlags("FULL_OPENCV", std::vector<double>(12, 0.1));
  ASSERT_FALSE(not_in_api.ok());
  auto params_only = CameraFromFlags("", {1.0});
  ASSERT_FALSE(params_only.ok());
  EXPECT_NE(params_only.status().message().find("--camera-model"), std::string::npos);
}

TEST(QueryInputs, UnreadableImageIsNamed) {
  const std::string dir = testing::MakeTempDir("cpfloc-client-inputs");
  const std::string fake = dir + "/not_an_image.jpg";
  std::ofstream(fake) << "plain text, not a JPEG";
  auto inputs = QueryInputs::Open({});
  ASSERT_TRUE(inputs.ok());
  for (const std::string& path : {fake, dir + "/missing.jpg"}) {
    auto query = (*inputs)->Load(path);
    ASSERT_FALSE(query.ok()) << path;
    EXPECT_NE(query.status().message().find(path), std::string::npos) << query.status().ToString();
  }
  std::filesystem::remove_all(dir);
}

TEST(QueryInputs, DatabaseEntriesTakeIntrinsicsFromTheListOrTheFlags) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  QueryInputOptions options;
  options.features_path = dataset + "/queries/query_features.db";
  options.queries_path = dataset + "/queries/queries_with_intrinsics.txt";
  auto inputs = QueryInputs::Open(options);
  ASSERT_TRUE(inputs.ok()) << inputs.status().ToString();
  auto query = (*inputs)->Load("0002.jpg");
  ASSERT_TRUE(query.ok()) << query.status().ToString();
  EXPECT_EQ(query->image_width, 1600u);
  EXPECT_EQ(query->image_height, 1067u);
  ASSERT_TRUE(query->intrinsics.has_value());
  EXPECT_EQ(query->intrinsics->colmap_model_id, 2);
  EXPECT_GT(query->view().num_features(), 1000u);
  EXPECT_EQ(query->descriptors.size(), query->view().num_features() * 128);

  options.camera = colmap::Camera{0, colmap::CameraModelId::kSimplePinhole, 0, 0, {1500.0, 800.0, 533.5}};
  options.queries_path.clear();
  inputs = QueryInputs::Open(options);
  ASSERT_TRUE(inputs.ok()) << inputs.status().ToString();
  query = (*inputs)->Load("0007.jpg");
  ASSERT_TRUE(query.ok()) << query.status().ToString();
  EXPECT_EQ(query->image_width, 1600u);  // from the database's camera
  ASSERT_TRUE(query->intrinsics.has_value());
  EXPECT_EQ(query->intrinsics->colmap_model_id, 0);
  EXPECT_EQ(query->intrinsics->params, (std::vector<double>{1500.0, 800.0, 533.5}));

  auto missing = (*inputs)->Load("9999.jpg");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("9999.jpg"), std::string::npos);
}

TEST(QueryInputs, FolderAsFeatureDatabaseIsRejected) {
  QueryInputOptions options;
  options.features_path = std::filesystem::temp_directory_path().string();
  auto inputs = QueryInputs::Open(options);
  ASSERT_FALSE(inputs.ok());
  EXPECT_NE(inputs.status().message().find("--features"), std::string::npos);
}

}  // namespace
}  // namespace cpfloc::client
