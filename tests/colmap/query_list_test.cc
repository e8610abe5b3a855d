#include "colmap/query_list.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "colmap/test_models.h"
#include "test_support/datasets.h"

namespace cpfloc::colmap {
namespace {

namespace fs = std::filesystem;
using testing::SameBits;
using testing::WriteText;

class QueryListTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = cpfloc::testing::MakeTempDir("colmap-queries"); }
  void TearDown() override { fs::remove_all(dir_); }
  std::string File(const std::string& name) const { return (fs::path(dir_) / name).string(); }
  void ExpectError(const std::string& text, int line, const std::string& fragment) {
    WriteText(File("q.txt"), text);
    auto read = ReadQueryList(File("q.txt"));
    ASSERT_FALSE(read.ok()) << text;
    EXPECT_EQ(read.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(read.status().message().find(File("q.txt") + ":" + std::to_string(line) + ":"),
              std::string::npos)
        << read.status().message();
    EXPECT_NE(read.status().message().find(fragment), std::string::npos) << read.status().message();
  }
  std::string dir_;
};

TEST_F(QueryListTest, ReadsTheCastleQueriesWithIntrinsics) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto queries = ReadQueryList(dataset + "/queries/queries_with_intrinsics.txt");
  ASSERT_TRUE(queries.ok()) << queries.status().ToString();
  ASSERT_EQ(queries->size(), 6u);
  const char* names[] = {"0002.jpg", "0007.jpg", "0012.jpg", "0017.jpg", "0022.jpg", "0027.jpg"};
  for (size_t i = 0; i < 6; ++i) {
    const QueryEntry& entry = (*queries)[i];
    EXPECT_EQ(entry.name, names[i]);
    ASSERT_TRUE(entry.camera.has_value());
    EXPECT_EQ(entry.camera->model, CameraModelId::kSimpleRadial);
    EXPECT_EQ(entry.camera->width, 1600u);
    EXPECT_EQ(entry.camera->height, 1067u);
    EXPECT_EQ(entry.camera->params,
              (std::vector<double>{1434.8531818960007, 792.03, 524.55, -0.00237746008542927}));
  }
}

TEST_F(QueryListTest, ReadsNameOnlyLists) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto queries = ReadQueryList(dataset + "/queries/query_list.txt");
  ASSERT_TRUE(queries.ok()) << queries.status().ToString();
  ASSERT_EQ(queries->size(), 6u);
  EXPECT_EQ(queries->back().name, "0027.jpg");
  for (const QueryEntry& entry : *queries) EXPECT_FALSE(entry.camera.has_value());
}

TEST_F(QueryListTest, RoundTripIsExact) {
  std::vector<QueryEntry> queries(3);
  queries[0].name = "a.jpg";
  queries[0].camera = Camera{0,
                             CameraModelId::kOpenCV,
                             640,
                             480,
                             {500.1, 501.2, 1.0 / 3.0, 240.25, 0.1, -0.01, 1e-4, -2e-5}};
  queries[1].name = "dir/b.png";
  queries[2].name = "c.jpg";
  queries[2].camera = Camera{0, CameraModelId::kSimplePinhole, 10, 20, {7.0, 5.0, 10.0}};
  ASSERT_TRUE(WriteQueryList(queries, File("out.txt")).ok());
  auto read = ReadQueryList(File("out.txt"));
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  ASSERT_EQ(read->size(), 3u);
  EXPECT_EQ((*read)[1].name, "dir/b.png");
  EXPECT_FALSE((*read)[1].camera.has_value());
  ASSERT_TRUE((*read)[0].camera.has_value());
  EXPECT_EQ((*read)[0].camera->model, CameraModelId::kOpenCV);
  for (size_t k = 0; k < 8; ++k)
    EXPECT_TRUE(SameBits((*read)[0].camera->params[k], queries[0].camera->params[k]));
  EXPECT_EQ((*read)[2].camera->params, queries[2].camera->params);
}

TEST_F(QueryListTest, BadLinesNameFileAndLine) {
  ExpectError("a.jpg\n\nb.jpg PINHOLE_X 10 10 1 2 3 4\n", 3, "unknown camera model 'PINHOLE_X'");
  ExpectError("a.jpg SIMPLE_RADIAL 1600 1067 1434.85 792.03 524.55\n", 1,
              "has 4 params, the line has 3");
  ExpectError("a.jpg SIMPLE_RADIAL 1600 1067 1434.85 792.03 524.55 -0.0024 7\n", 1,
              "has 4 params, the line has 5");
  ExpectError("# header\na.jpg SIMPLE_RADIAL 1600 1067 1434.85 abc 524.55 -0.0024\n", 2,
              "'abc' is not a finite number");
  ExpectError("a.jpg SIMPLE_RADIAL 1600.5 1067 1 2 3 4\n", 1, "WIDTH '1600.5' is not an integer");
  ExpectError("a.jpg SIMPLE_RADIAL\n", 1, "missing WIDTH");
  ExpectError("a.jpg SIMPLE_RADIAL 0 0 100 0 0 0\n", 1, "image size 0x0; width and height must be >= 1");
  ExpectError("a.jpg\nb.jpg\na.jpg\n", 3, "duplicate query 'a.jpg' (first on line 1)");
}

TEST_F(QueryListTest, UnknownModelIsReportedAsSuchNotAsABadWidth) {
  // A garbage line: its second token is read as the model, and that is what is wrong with it.
  const std::string accepted =
      "SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, OPENCV_FISHEYE, FULL_OPENCV, FOV, "
      "SIMPLE_RADIAL_FISHEYE, RADIAL_FISHEYE, THIN_PRISM_FISHEYE";
  ExpectError("a.jpg\nthis is not a query line\n", 2, "unknown camera model 'is'");
  ExpectError("a.jpg\nthis is not a query line\n", 2, accepted);
  ExpectError("a.jpg garbage\n", 1, "unknown camera model 'garbage'");
  ExpectError("a.jpg simple_radial 1600 1067 1 2 3 4\n", 1, "unknown camera model 'simple_radial'");
  WriteText(File("q.txt"), "a.jpg\nthis is not a query line\n");
  const auto read = ReadQueryList(File("q.txt"));
  ASSERT_FALSE(read.ok());
  EXPECT_EQ(read.status().message().find("WIDTH"), std::string::npos) << read.status().message();
}

TEST_F(QueryListTest, MissingFileIsNotFound) {
  auto read = ReadQueryList(File("none.txt"));
  ASSERT_FALSE(read.ok());
  EXPECT_EQ(read.status().code(), StatusCode::kNotFound);
  EXPECT_NE(read.status().message().find(File("none.txt")), std::string::npos);
}

}  // namespace
}  // namespace cpfloc::colmap
