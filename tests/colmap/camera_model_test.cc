#include <gtest/gtest.h>

#include "colmap/reconstruction_io.h"

namespace cpfloc::colmap {
namespace {

TEST(CameraModelTest, NamesAndParamCountsOfAllModels) {
  const std::pair<const char*, int> expected[] = {{"SIMPLE_PINHOLE", 3},
                                                  {"PINHOLE", 4},
                                                  {"SIMPLE_RADIAL", 4},
                                                  {"RADIAL", 5},
                                                  {"OPENCV", 8},
                                                  {"OPENCV_FISHEYE", 8},
                                                  {"FULL_OPENCV", 12},
                                                  {"FOV", 5},
                                                  {"SIMPLE_RADIAL_FISHEYE", 4},
                                                  {"RADIAL_FISHEYE", 5},
                                                  {"THIN_PRISM_FISHEYE", 12}};
  for (int id = 0; id < 11; ++id) {
    const auto model = static_cast<CameraModelId>(id);
    EXPECT_STREQ(CameraModelName(model), expected[id].first);
    EXPECT_EQ(CameraModelNumParams(model), expected[id].second);
    auto from_name = CameraModelFromName(expected[id].first);
    ASSERT_TRUE(from_name.ok());
    EXPECT_EQ(*from_name, model);
    auto from_id = CameraModelFromId(id);
    ASSERT_TRUE(from_id.ok());
    EXPECT_EQ(*from_id, model);
  }
}

TEST(CameraModelTest, UnknownModelsAreErrors) {
  auto by_name = CameraModelFromName("simple_radial");
  ASSERT_FALSE(by_name.ok());
  EXPECT_EQ(by_name.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(by_name.status().message().find("'simple_radial'"), std::string::npos);
  EXPECT_FALSE(CameraModelFromId(11).ok());
  EXPECT_FALSE(CameraModelFromId(-1).ok());
  EXPECT_STREQ(CameraModelName(static_cast<CameraModelId>(42)), "UNKNOWN");
  EXPECT_EQ(CameraModelNumParams(static_cast<CameraModelId>(42)), -1);
}

}  // namespace
}  // namespace cpfloc::colmap
