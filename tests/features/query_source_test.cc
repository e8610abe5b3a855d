// QuerySource over the castle query database and over the query image folder.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "colmap/database.h"
#include "colmap/query_list.h"
#include "features/query_source.h"
#include "pipeline/castle_test_data.h"
#include "test_support/datasets.h"
#include "util/descriptor.h"

namespace cpfloc {
namespace {

using ::testing::HasSubstr;

struct TempDir {
  std::string path = testing::MakeTempDir("cpfloc-query-source-test");
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

// name -> keypoint rows, read with SQLite directly (independently of colmap::FeatureDatabase).
std::map<std::string, int> KeypointRowsByName(const std::string& db_path) {
  std::map<std::string, int> rows;
  sqlite3* db = nullptr;
  const std::string uri = "file:" + db_path + "?mode=ro";
  if (sqlite3_open_v2(uri.c_str(), &db, SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, nullptr) != SQLITE_OK) {
    ADD_FAILURE() << "cannot open " << db_path;
    sqlite3_close(db);
    return rows;
  }
  sqlite3_stmt* stmt = nullptr;
  const char* sql =
      "SELECT images.name, keypoints.rows FROM images JOIN keypoints ON images.image_id = "
      "keypoints.image_id";
  if (sqlite3_prepare_v2(db, sql, -1, &stmt, nullptr) == SQLITE_OK) {
    while (sqlite3_step(stmt) == SQLITE_ROW) {
      rows[reinterpret_cast<const char*>(sqlite3_column_text(stmt, 0))] = sqlite3_column_int(stmt, 1);
    }
  } else {
    ADD_FAILURE() << sqlite3_errmsg(db);
  }
  sqlite3_finalize(stmt);
  sqlite3_close(db);
  return rows;
}

class QuerySourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    CPFLOC_REQUIRE_DATASET(castle, "strecha_castle_p30");
    castle_ = castle;
    auto entries = colmap::ReadQueryList(castle_ + "/queries/queries_with_intrinsics.txt");
    ASSERT_TRUE(entries.ok()) << entries.status().ToString();
    entries_ = std::move(entries).value();
    ASSERT_EQ(entries_.size(), 6u);
  }
  std::string castle_;
  std::vector<colmap::QueryEntry> entries_;
};

TEST_F(QuerySourceTest, DatabaseGivesEveryQueryWithItsStoredCountsSizeAndIntrinsics) {
  const std::string db = castle_ + "/queries/query_features.db";
  const auto rows = KeypointRowsByName(db);
  ASSERT_EQ(rows.size(), 6u);
  auto source = QuerySource::Open(db);
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  for (const auto& entry : entries_) {
    SCOPED_TRACE(entry.name);
    const auto query = (*source)->Load(entry);
    ASSERT_TRUE(query.ok()) << query.status().ToString();
    const size_t n = query->keypoints_xy.size() / 2;
    EXPECT_EQ(static_cast<int>(n), rows.at(entry.name));
    EXPECT_EQ(query->descriptors.size(), n * kDescriptorDim);
    EXPECT_EQ(query->image_width, entry.camera->width);
    EXPECT_EQ(query->image_height, entry.camera->height);
    ASSERT_TRUE(query->intrinsics.has_value());
    EXPECT_EQ(query->intrinsics->colmap_model_id, 2);  // SIMPLE_RADIAL
    EXPECT_EQ(query->intrinsics->params, entry.camera->params);
    EXPECT_TRUE(ValidateQuery(query->view(), 100000, 100000).ok());
    EXPECT_EQ(DetectDescriptorKind(query->descriptors, n), DescriptorKind::kRootSift);
  }
}

TEST_F(QuerySourceTest, DatabaseEntryWithoutIntrinsicsTakesTheSizeFromTheDatabaseCamera) {
  auto source = QuerySource::Open(castle_ + "/queries/query_features.db");
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  colmap::QueryEntry bare;
  bare.name = entries_[0].name;
  const auto query = (*source)->Load(bare);
  ASSERT_TRUE(query.ok()) << query.status().ToString();
  EXPECT_FALSE(query->intrinsics.has_value());
  EXPECT_EQ(query->image_width, 1600u);
  EXPECT_EQ(query->image_height, 1067u);
}

TEST_F(QuerySourceTest, UnknownImageNameIsNotFoundNamingItInBothKinds) {
  colmap::QueryEntry unknown;
  unknown.name = "9999.jpg";
  for (const std::string& path :
       {castle_ + "/queries/query_features.db", castle_ + "/queries/images"}) {
    auto source = QuerySource::Open(path);
    ASSERT_TRUE(source.ok()) << source.status().ToString();
    const auto query = (*source)->Load(unknown);
    ASSERT_FALSE(query.ok()) << path;
    EXPECT_EQ(query.status().code(), StatusCode::kNotFound) << query.status().ToString();
    EXPECT_THAT(query.status().message(), HasSubstr("9999.jpg"));
  }
}

TEST(QuerySourceOpenTest, MissingPathIsNotFoundNamingIt) {
  TempDir dir;
  const std::string path = dir.path + "/missing.db";
  const auto source = QuerySource::Open(path);
  ASSERT_FALSE(source.ok());
  EXPECT_EQ(source.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(source.status().message(), HasSubstr(path));
}

TEST(QuerySourceOpenTest, AFileThatIsNotADatabaseIsAnError) {
  TempDir dir;
  const std::string path = dir.path + "/garbage.db";
  std::ofstream(path) << "not sqlite at all, just some text that is long enough to be a header";
  const auto source = QuerySource::Open(path);
  ASSERT_FALSE(source.ok());
  EXPECT_THAT(source.status().message(), HasSubstr(path));
}

// A database whose keypoint and descriptor rows disagree: InvalidArgument naming the image.
TEST(QuerySourceOpenTest, KeypointDescriptorCountMismatchInTheDatabaseIsRejected) {
  TempDir dir;
  const std::string path = dir.path + "/mismatch.db";
  {
    auto db = colmap::FeatureDatabase::Create(path);
    ASSERT_TRUE(db.ok()) << db.status().ToString();
    colmap::Camera camera;
    camera.camera_id = 1;
    camera.model = colmap::CameraModelId::kSimplePinhole;
    camera.width = 640;
    camera.height = 480;
    camera.params = {500, 320, 240};
    ASSERT_TRUE((*db)->WriteCamera(camera).ok());
    ASSERT_TRUE((*db)->WriteImage({1, "a.jpg", 1}).ok());
    colmap::Keypoints keypoints;
    keypoints.num_keypoints = 3;
    keypoints.cols = 2;
    keypoints.data = {10, 10, 20, 20, 30, 30};
    ASSERT_TRUE((*db)->WriteKeypoints(1, keypoints).ok());
    colmap::Descriptors descriptors;
    descriptors.num_descriptors = 2;
    descriptors.data.assign(2 * kDescriptorDim, 40);
    ASSERT_TRUE((*db)->WriteDescriptors(1, descriptors).ok());
  }
  auto source = QuerySource::Open(path);
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  colmap::QueryEntry entry;
  entry.name = "a.jpg";
  const auto query = (*source)->Load(entry);
  ASSERT_FALSE(query.ok());
  EXPECT_EQ(query.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(query.status().message(), HasSubstr("a.jpg"));
  EXPECT_THAT(query.status().message(), HasSubstr("3 keypoints"));
  EXPECT_THAT(query.status().message(), HasSubstr("2 descriptors"));
}

TEST_F(QuerySourceTest, ConcurrentDatabaseLoadsGiveTheSameQueries) {
  auto source = QuerySource::Open(castle_ + "/queries/query_features.db");
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  std::vector<Query> expected;
  for (const auto& entry : entries_) expected.push_back(*(*source)->Load(entry));
  std::atomic<int> mismatches{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 3; ++t) {
    threads.emplace_back([&, t] {
      for (size_t k = 0; k < entries_.size(); ++k) {
        const size_t i = (k + t) % entries_.size();
        const auto query = (*source)->Load(entries_[i]);
        if (!query.ok() || query->keypoints_xy != expected[i].keypoints_xy ||
            query->descriptors != expected[i].descriptors) {
          ++mismatches;
        }
      }
    });
  }
  for (auto& thread : threads) thread.join();
  EXPECT_EQ(mismatches.load(), 0);
}

TEST_F(QuerySourceTest, ImageFolderExtractsRootSiftWithTheListsIntrinsics) {
  auto source = QuerySource::Open(castle_ + "/queries/images");
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  const auto query = (*source)->Load(entries_[0]);
  ASSERT_TRUE(query.ok()) << query.status().ToString();
  const size_t n = query->keypoints_xy.size() / 2;
  EXPECT_GE(n, 2000u);
  EXPECT_EQ(query->image_width, 1600u);
  EXPECT_EQ(query->image_height, 1067u);
  ASSERT_TRUE(query->intrinsics.has_value());
  EXPECT_EQ(query->intrinsics->params, entries_[0].camera->params);
  EXPECT_TRUE(ValidateQuery(query->view(), 100000, 100000).ok());
  EXPECT_EQ(DetectDescriptorKind(query->descriptors, n), DescriptorKind::kRootSift);
}

TEST_F(QuerySourceTest, ImageFolderRejectsAListSizeThatDisagreesWithTheImage) {
  auto source = QuerySource::Open(castle_ + "/queries/images");
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  colmap::QueryEntry wrong = entries_[0];
  wrong.camera->width = 3072;
  wrong.camera->height = 2048;
  const auto query = (*source)->Load(wrong);
  ASSERT_FALSE(query.ok());
  EXPECT_EQ(query.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(query.status().message(), HasSubstr("1600x1067"));
  EXPECT_THAT(query.status().message(), HasSubstr("3072x2048"));
}

// The whole path from a JPEG: OpenCV SIFT (not COLMAP's) -> RootSIFT -> the castle map.
TEST_F(QuerySourceTest, CastleQueryFromItsJpegLocalizesAgainstTheCastleModel) {
  const testing::CastleModel* castle_model = testing::GetCastleModel(castle_);
  ASSERT_NE(castle_model, nullptr);
  auto localizer = Localizer::Create(castle_model->model);
  ASSERT_TRUE(localizer.ok()) << localizer.status().ToString();
  auto source = QuerySource::Open(castle_ + "/queries/images");
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  const auto query = (*source)->Load(entries_[0]);
  ASSERT_TRUE(query.ok()) << query.status().ToString();
  const auto references = testing::LoadReferencePoses(castle_);
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    LocalizerOptions options = (*localizer)->options();
    options.focal_mode = mode;
    const auto result = (*localizer)->Localize(query->view(), options);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    std::vector<testing::NamedQuery> named = {{entries_[0], *query}};
    const auto errors = testing::EvaluateAndPrint(
        std::string("0002.jpg from the JPEG (OpenCV SIFT), ") +
            (mode == FocalMode::kKnown ? "known" : "unknown") + " focal",
        named, {*result}, references);
    ASSERT_TRUE(result->success) << result->failure_reason;
    EXPECT_LE(errors[0].position_m, 0.25);
    EXPECT_LE(errors[0].rotation_deg, 2.0);
  }
}


// The inverse of COLMAP's RootSIFT quantisation, back to L2-normalised uint8 SIFT.
std::vector<uint8_t> RootSiftToL2Sift(const std::vector<uint8_t>& root_sift) {
  std::vector<uint8_t> sift(root_sift.size());
  for (size_t row = 0; row < root_sift.size() / kDescriptorDim; ++row) {
    double squared[kDescriptorDim], norm = 0.0;
    for (int i = 0; i < kDescriptorDim; ++i) {
      const double v = root_sift[row * kDescriptorDim + i] / 512.0;
      squared[i] = v * v;
      norm += squared[i] * squared[i];
    }
    norm = std::sqrt(norm);
    for (int i = 0; i < kDescriptorDim; ++i) {
      sift[row * kDescriptorDim + i] =
          static_cast<uint8_t>(std::min(255.0, std::round(512.0 * squared[i] / norm)));
    }
  }
  return sift;
}

// A query database of plain L2-normalised SIFT is converted to RootSIFT on load (the detection
// the builder uses), and then localizes; the localizer itself refuses the unconverted rows.
TEST_F(QuerySourceTest, PlainSiftDatabaseIsConvertedToRootSift) {
  auto castle_source = QuerySource::Open(castle_ + "/queries/query_features.db");
  ASSERT_TRUE(castle_source.ok());
  const auto original = (*castle_source)->Load(entries_[0]);
  ASSERT_TRUE(original.ok()) << original.status().ToString();
  const size_t n = original->keypoints_xy.size() / 2;
  const std::vector<uint8_t> sift = RootSiftToL2Sift(original->descriptors);
  ASSERT_EQ(DetectDescriptorKind(sift, n), DescriptorKind::kSift);
  const Status refused = ValidateRootSiftDescriptors(sift, n);
  EXPECT_EQ(refused.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(refused.message(), HasSubstr("L2-normalised SIFT, not RootSIFT"));

  TempDir dir;
  const std::string path = dir.path + "/sift.db";
  {
    auto db = colmap::FeatureDatabase::Create(path);
    ASSERT_TRUE(db.ok()) << db.status().ToString();
    colmap::Camera camera;
    camera.camera_id = 1;
    camera.model = colmap::CameraModelId::kSimplePinhole;
    camera.width = static_cast<int>(original->image_width);
    camera.height = static_cast<int>(original->image_height);
    camera.params = {1500, camera.width / 2.0, camera.height / 2.0};
    ASSERT_TRUE((*db)->WriteCamera(camera).ok());
    ASSERT_TRUE((*db)->WriteImage({1, "plain_sift.jpg", 1}).ok());
    colmap::Keypoints keypoints;
    keypoints.num_keypoints = static_cast<uint32_t>(n);
    keypoints.cols = 2;
    keypoints.data = original->keypoints_xy;
    ASSERT_TRUE((*db)->WriteKeypoints(1, keypoints).ok());
    colmap::Descriptors descriptors;
    descriptors.num_descriptors = static_cast<uint32_t>(n);
    descriptors.data = sift;
    ASSERT_TRUE((*db)->WriteDescriptors(1, descriptors).ok());
  }
  auto source = QuerySource::Open(path);
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  colmap::QueryEntry entry = entries_[0];
  entry.name = "plain_sift.jpg";
  const auto converted = (*source)->Load(entry);
  ASSERT_TRUE(converted.ok()) << converted.status().ToString();
  ASSERT_EQ(converted->descriptors.size(), original->descriptors.size());
  EXPECT_TRUE(ValidateRootSiftDescriptors(converted->descriptors, n).ok());
  // Back to the original RootSIFT up to the two roundings.
  double total_difference = 0.0;
  for (size_t i = 0; i < converted->descriptors.size(); ++i) {
    total_difference += std::abs(int(converted->descriptors[i]) - int(original->descriptors[i]));
  }
  EXPECT_LT(total_difference / converted->descriptors.size(), 1.5);
  const auto* castle_model = testing::GetCastleModel(castle_);
  ASSERT_NE(castle_model, nullptr);
  auto localizer = Localizer::Create(castle_model->model);
  ASSERT_TRUE(localizer.ok());
  const auto result = (*localizer)->Localize(converted->view());
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_TRUE(result->success) << result->failure_reason;
}

}  // namespace
}  // namespace cpfloc
