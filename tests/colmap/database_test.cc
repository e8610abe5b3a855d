#include "colmap/database.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <filesystem>

#include "colmap/query_list.h"
#include "colmap/reconstruction_io.h"
#include "test_support/datasets.h"
#include "util/progress.h"

namespace cpfloc::colmap {
namespace {

namespace fs = std::filesystem;

class DatabaseTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Progress::SetQuiet(true);
    dir_ = cpfloc::testing::MakeTempDir("colmap-db");
  }
  void TearDown() override {
    fs::permissions(dir_, fs::perms::owner_all, fs::perm_options::add);
    fs::remove_all(dir_);
  }
  std::string File(const std::string& name) const { return (fs::path(dir_) / name).string(); }

  // A tiny database: camera 3, images 10 and 11, features for both.
  std::string MakeTinyDatabase() {
    const std::string path = File("tiny.db");
    auto db = FeatureDatabase::Create(path);
    EXPECT_TRUE(db.ok()) << db.status().ToString();
    FeatureDatabase& database = **db;
    EXPECT_TRUE(database.BeginTransaction().ok());
    EXPECT_TRUE(
        database.WriteCamera({3, CameraModelId::kPinhole, 640, 480, {500.5, 501.5, 320, 240}})
            .ok());
    EXPECT_TRUE(database.WriteImage({10, "a.jpg", 3}).ok());
    EXPECT_TRUE(database.WriteImage({11, "sub/b.jpg", 3}).ok());
    for (uint32_t image_id : {10u, 11u}) {
      Keypoints keypoints;
      keypoints.num_keypoints = 5;
      keypoints.cols = 6;
      Descriptors descriptors;
      descriptors.num_descriptors = 5;
      for (uint32_t i = 0; i < 5 * 6; ++i)
        keypoints.data.push_back(static_cast<float>(image_id) + 0.25f * i);
      for (uint32_t i = 0; i < 5 * 128; ++i)
        descriptors.data.push_back(static_cast<uint8_t>((i * 7 + image_id) & 0xff));
      EXPECT_TRUE(database.WriteKeypoints(image_id, keypoints).ok());
      EXPECT_TRUE(database.WriteDescriptors(image_id, descriptors).ok());
    }
    EXPECT_TRUE(database.CommitTransaction().ok());
    return path;
  }

  void Exec(const std::string& path, const std::string& sql) {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    char* error = nullptr;
    EXPECT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error), SQLITE_OK)
        << (error ? error : "");
    sqlite3_free(error);
    sqlite3_close(db);
  }

  static std::vector<std::string> Query(const std::string& uri, const std::string& sql) {
    sqlite3* db = nullptr;
    std::vector<std::string> rows;
    if (sqlite3_open_v2(uri.c_str(), &db, SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, nullptr) ==
        SQLITE_OK) {
      sqlite3_exec(
          db, sql.c_str(),
          [](void* out, int n, char** values, char**) {
            std::string row;
            for (int i = 0; i < n; ++i)
              row += std::string(i ? "|" : "") + (values[i] ? values[i] : "NULL");
            static_cast<std::vector<std::string>*>(out)->push_back(row);
            return 0;
          },
          &rows, nullptr);
    }
    sqlite3_close(db);
    return rows;
  }

  std::string dir_;
};

TEST_F(DatabaseTest, CastleMapDatabaseMatchesImagesTxt) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto model = ReadReconstructionText(dataset + "/map");
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  auto db = FeatureDatabase::OpenReadOnly(dataset + "/map/database.db");
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  auto images = (*db)->ReadImages();
  ASSERT_TRUE(images.ok()) << images.status().ToString();
  ASSERT_EQ(images->size(), 24u);
  for (const DatabaseImage& image : *images) {
    ASSERT_EQ(model->images.count(image.image_id), 1u) << image.image_id;
    const Image& reference = model->images.at(image.image_id);
    EXPECT_EQ(image.name, reference.name);
    auto keypoints = (*db)->ReadKeypoints(image.image_id);
    ASSERT_TRUE(keypoints.ok()) << keypoints.status().ToString();
    EXPECT_EQ(keypoints->cols, 6u);
    ASSERT_EQ(keypoints->num_keypoints, reference.points2D.size()) << image.name;
    size_t position_mismatches = 0;
    for (uint32_t i = 0; i < keypoints->num_keypoints; ++i) {
      // images.txt holds the float32 keypoint positions written as doubles.
      if (keypoints->x(i) != static_cast<float>(reference.points2D[i].xy.x()) ||
          keypoints->y(i) != static_cast<float>(reference.points2D[i].xy.y())) {
        ++position_mismatches;
      }
    }
    EXPECT_EQ(position_mismatches, 0u) << image.name;
    auto descriptors = (*db)->ReadDescriptors(image.image_id);
    ASSERT_TRUE(descriptors.ok()) << descriptors.status().ToString();
    EXPECT_EQ(descriptors->num_descriptors, reference.points2D.size());
    EXPECT_EQ(descriptors->data.size(), reference.points2D.size() * 128);
  }
  auto cameras = (*db)->ReadCameras();
  ASSERT_TRUE(cameras.ok()) << cameras.status().ToString();
  ASSERT_EQ(cameras->size(), 1u);
  EXPECT_EQ(cameras->front().model, CameraModelId::kSimpleRadial);
  // README: the database keeps the initial parameters 1438.7, 792.03, 524.55, 0.
  EXPECT_EQ(cameras->front().params, (std::vector<double>{1438.7, 792.03, 524.55, 0.0}));
  auto keypoint_ids = (*db)->ReadKeypointImageIds();
  ASSERT_TRUE(keypoint_ids.ok());
  EXPECT_EQ(keypoint_ids->size(), 24u);
}

TEST_F(DatabaseTest, CastleQueryDatabaseHoldsTheSixQueries) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto db = FeatureDatabase::OpenReadOnly(dataset + "/queries/query_features.db");
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  auto images = (*db)->ReadImages();
  ASSERT_TRUE(images.ok()) << images.status().ToString();
  auto queries = ReadQueryList(dataset + "/queries/query_list.txt");
  ASSERT_TRUE(queries.ok()) << queries.status().ToString();
  ASSERT_EQ(images->size(), 6u);
  ASSERT_EQ(queries->size(), 6u);
  const uint32_t expected_ids[] = {3, 8, 13, 18, 23, 28};  // README: ids of the full database
  for (size_t i = 0; i < 6; ++i) {
    EXPECT_EQ((*images)[i].image_id, expected_ids[i]);
    EXPECT_EQ((*images)[i].name, (*queries)[i].name);
    auto keypoints = (*db)->ReadKeypoints((*images)[i].image_id);
    auto descriptors = (*db)->ReadDescriptors((*images)[i].image_id);
    ASSERT_TRUE(keypoints.ok()) << keypoints.status().ToString();
    ASSERT_TRUE(descriptors.ok()) << descriptors.status().ToString();
    EXPECT_GT(keypoints->num_keypoints, 1000u);
    EXPECT_EQ(keypoints->num_keypoints, descriptors->num_descriptors);
  }
}

TEST_F(DatabaseTest, CreateWritesColmapSchemaAndReadsBack) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const std::string path = MakeTinyDatabase();
  const std::string castle_uri = "file:" + dataset + "/map/database.db?mode=ro";
  const std::string schema_sql =
      "SELECT type, name, tbl_name, sql FROM sqlite_master ORDER BY rowid";
  EXPECT_EQ(Query("file:" + path + "?mode=ro", schema_sql), Query(castle_uri, schema_sql));
  EXPECT_EQ(Query("file:" + path + "?mode=ro", "PRAGMA journal_mode"),
            (std::vector<std::string>{"delete"}));
  EXPECT_EQ(Query("file:" + path + "?mode=ro", "PRAGMA user_version"),
            Query(castle_uri, "PRAGMA user_version"));

  // Read back from a read-only folder.
  fs::permissions(dir_, fs::perms::owner_write | fs::perms::group_write | fs::perms::others_write,
                  fs::perm_options::remove);
  auto db = FeatureDatabase::OpenReadOnly(path);
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  auto cameras = (*db)->ReadCameras();
  ASSERT_TRUE(cameras.ok());
  ASSERT_EQ(cameras->size(), 1u);
  EXPECT_EQ(cameras->front().camera_id, 3u);
  EXPECT_EQ(cameras->front().model, CameraModelId::kPinhole);
  EXPECT_EQ(cameras->front().width, 640u);
  EXPECT_EQ(cameras->front().params, (std::vector<double>{500.5, 501.5, 320, 240}));
  auto images = (*db)->ReadImages();
  ASSERT_TRUE(images.ok());
  ASSERT_EQ(images->size(), 2u);
  EXPECT_EQ((*images)[1].image_id, 11u);
  EXPECT_EQ((*images)[1].name, "sub/b.jpg");
  EXPECT_EQ((*images)[1].camera_id, 3u);
  auto keypoints = (*db)->ReadKeypoints(11);
  ASSERT_TRUE(keypoints.ok());
  ASSERT_EQ(keypoints->num_keypoints, 5u);
  EXPECT_EQ(keypoints->x(2), 11.0f + 0.25f * 12);
  EXPECT_EQ(keypoints->y(2), 11.0f + 0.25f * 13);
  auto descriptors = (*db)->ReadDescriptors(10);
  ASSERT_TRUE(descriptors.ok());
  ASSERT_EQ(descriptors->data.size(), 5u * 128);
  EXPECT_EQ(descriptors->data[129], static_cast<uint8_t>((129 * 7 + 10) & 0xff));
  EXPECT_EQ((*db)->WriteImage({12, "c.jpg", 3}).code(), StatusCode::kFailedPrecondition);
  EXPECT_FALSE(fs::exists(path + "-journal"));
}

TEST_F(DatabaseTest, CreateRefusesExistingFilesAndDuplicateIds) {
  const std::string path = MakeTinyDatabase();
  auto again = FeatureDatabase::Create(path);
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.status().code(), StatusCode::kAlreadyExists);
  fs::remove(path);
  auto db = FeatureDatabase::Create(path);
  ASSERT_TRUE(db.ok());
  ASSERT_TRUE((*db)->WriteImage({1, "a.jpg", 1}).ok());
  const Status duplicate = (*db)->WriteImage({2, "a.jpg", 1});
  EXPECT_FALSE(duplicate.ok());
  EXPECT_NE(duplicate.message().find("image_id 2"), std::string::npos) << duplicate.message();
  Keypoints bad;
  bad.num_keypoints = 2;
  bad.cols = 6;
  bad.data.resize(11);
  EXPECT_EQ((*db)->WriteKeypoints(1, bad).code(), StatusCode::kInvalidArgument);
}

TEST_F(DatabaseTest, RollbackDiscardsWrites) {
  const std::string path = File("rollback.db");
  {
    auto db = FeatureDatabase::Create(path);
    ASSERT_TRUE(db.ok());
    ASSERT_TRUE((*db)->BeginTransaction().ok());
    ASSERT_TRUE((*db)->WriteImage({1, "a.jpg", 1}).ok());
    ASSERT_TRUE((*db)->RollbackTransaction().ok());
    ASSERT_TRUE((*db)->BeginTransaction().ok());
    ASSERT_TRUE((*db)->WriteImage({2, "b.jpg", 1}).ok());
    // Destroyed with the transaction open: rolled back too.
  }
  auto db = FeatureDatabase::OpenReadOnly(path);
  ASSERT_TRUE(db.ok());
  auto images = (*db)->ReadImages();
  ASSERT_TRUE(images.ok());
  EXPECT_TRUE(images->empty());
}

TEST_F(DatabaseTest, WrongDescriptorBlobsAreErrorsNamingFileAndImage) {
  const std::string path = MakeTinyDatabase();
  Exec(path, "UPDATE descriptors SET data = zeroblob(100) WHERE image_id = 11");
  Exec(path, "UPDATE descriptors SET cols = 64 WHERE image_id = 10");
  Exec(path, "UPDATE keypoints SET cols = 5 WHERE image_id = 10");
  Exec(path, "UPDATE keypoints SET data = zeroblob(8) WHERE image_id = 11");
  auto db = FeatureDatabase::OpenReadOnly(path);
  ASSERT_TRUE(db.ok());
  const auto expect_error = [&](const Status& status, const std::string& fragment) {
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument) << status.ToString();
    EXPECT_NE(status.message().find(path), std::string::npos) << status.message();
    EXPECT_NE(status.message().find(fragment), std::string::npos) << status.message();
  };
  expect_error((*db)->ReadDescriptors(11).status(),
               "image_id 11: data blob has 100 bytes, expected 640");
  expect_error((*db)->ReadDescriptors(10).status(), "image_id 10: cols 64, expected 128");
  expect_error((*db)->ReadKeypoints(10).status(), "image_id 10: cols 5");
  expect_error((*db)->ReadKeypoints(11).status(),
               "image_id 11: data blob has 8 bytes, expected 120");
  auto missing = (*db)->ReadKeypoints(99);
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("image_id 99"), std::string::npos);
  Exec(path, "UPDATE cameras SET params = zeroblob(24)");
  auto reopened = FeatureDatabase::OpenReadOnly(path);
  ASSERT_TRUE(reopened.ok());
  expect_error((*reopened)->ReadCameras().status(), "camera_id 3: params blob has 24 bytes");
}

TEST_F(DatabaseTest, MissingOrForeignFilesAreErrors) {
  auto missing = FeatureDatabase::OpenReadOnly(File("none.db"));
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find(File("none.db")), std::string::npos);
  const std::string text = File("text.db");
  FILE* f = std::fopen(text.c_str(), "w");
  std::fputs("this is not sqlite at all, just some text to fill a page\n", f);
  std::fclose(f);
  auto foreign = FeatureDatabase::OpenReadOnly(text);
  ASSERT_FALSE(foreign.ok());
  EXPECT_NE(foreign.status().message().find(text), std::string::npos);
  const std::string other = File("other.db");
  Exec(other, "CREATE TABLE t(x)");
  auto not_colmap = FeatureDatabase::OpenReadOnly(other);
  ASSERT_FALSE(not_colmap.ok());
  EXPECT_NE(not_colmap.status().message().find("no table 'cameras'"), std::string::npos);
}

TEST_F(DatabaseTest, PathsWithUriCharactersOpen) {
  const std::string tiny = MakeTinyDatabase();
  const std::string odd = File("odd?name#1%.db");
  fs::rename(tiny, odd);
  auto db = FeatureDatabase::OpenReadOnly(odd);
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  auto images = (*db)->ReadImages();
  ASSERT_TRUE(images.ok());
  EXPECT_EQ(images->size(), 2u);
}

}  // namespace
}  // namespace cpfloc::colmap
